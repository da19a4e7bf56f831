"""Exit codes, and the touch-up programs: written per stretch through the cell's post,
parsed back, reach-checked and gated like a plan's (a held rework is not uploaded)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from gluekit_plugins.posts.fanuc_ls import read_back

from gluekit.api import apply_transform, invert_transform
from gluekit.inspection.cli import main
from gluekit.inspection.inputs import plan_curves, read_plan
from gluekit.recipe import load_cell
from gluekit.release import UNMARKED_SUFFIX

from ._inspect_pair import Pair, copy_plan, ftp_cell, load

LOOSE = [
    "inspect.max_gap_mm=1000",
    "inspect.area_min_ratio=0.01",
    "inspect.area_max_ratio=10",
    "inspect.max_offset_mm=50",
]


def test_exit_codes_pass_rework_usage(pair: Pair, tmp_path: Path) -> None:
    plan = copy_plan(pair, tmp_path)
    loose = [a for item in LOOSE for a in ("--set", item)]
    assert main([str(pair.after), "--plan", str(plan), *loose]) == 0
    result = load(plan.parent / "inspection.json")
    assert result["status"] == "pass" and result["reasons"] == [] and result["programs"] == []
    assert all(s["verdict"] == "pass" for s in result["seams"])
    assert main([str(pair.after), "--plan", str(plan)]) == 1
    assert load(plan.parent / "inspection.json")["status"] == "rework"
    with pytest.raises(SystemExit) as stop:  # argparse: --plan is required
        main([str(pair.after)])
    assert stop.value.code == 2


def test_rework_programs_follow_the_plan_over_each_stretch(inspected: dict, pair: Pair) -> None:
    """One program per stretch (gap, thin, offset; excess is manual); the poses parsed
    back from the written text lie on the plan's corner over the stretch and its overlap
    (and the lead-in and -out before and after it)."""
    folder = pair.plan.parent
    rework = inspected["rework"]
    assert rework["status"] == "released", rework["reasons"]
    kinds = sorted(k for s in rework["stretches"] for k in s["kinds"])
    assert kinds == ["gap", "offset", "thin"]
    plan, _ = read_plan(pair.plan)
    curves = {c.seam_id: c for c in plan_curves(plan)}
    cell = load_cell(Path(plan.cell.path))
    scan_from_robot = invert_transform(cell.calibration["robot_from_tracker"])
    overlap = inspected["inspect"]["params"]["overlap_mm"]
    for st in rework["stretches"]:
        entry = next(p for p in inspected["programs"] if p["name"] == st["program"])
        assert entry["released"] and entry["post"] == "fanuc_ls"
        text = (folder / entry["path"]).read_text()
        read = read_back({Path(entry["path"]).name: text}, entry["name"])[1]
        poses = np.array([pose for pose, *_ in read])
        tcp = apply_transform(scan_from_robot, poses[:, :3, 3])
        curve = curves[st["seam_id"]]
        _, s, pts = curve.sample(0.1)
        d = np.linalg.norm(tcp[:, None, :] - pts[None, :, :], axis=2)
        on = d.min(axis=1) < 0.05  # mm: the bead poses, on the corner
        assert on.sum() >= 2
        s_on = s[d.argmin(axis=1)[on]]
        defects = [
            d
            for seam in inspected["seams"]
            if seam["id"] == st["seam_id"]
            for d in seam["defects"]
            if d["kind"] in st["kinds"]
        ]
        lo = max(min(d["s0_mm"] for d in defects) - overlap, 0.0)
        hi = min(max(d["s1_mm"] for d in defects) + overlap, s[-1])
        lead = 10.0  # the recipe's bisector frames: lead-in and -out along the corner
        assert lo - lead - 0.5 <= s_on.min() <= lo + 0.5, (s_on, lo)
        assert hi - 0.5 <= s_on.max() <= hi + lead + 0.5, (s_on, hi)


def test_released_rework_is_uploaded_and_held_rework_is_not(
    pair: Pair, tmp_path: Path, controller: tuple[int, Path]
) -> None:
    port, root = controller
    cell = ftp_cell(tmp_path, port)
    plan = copy_plan(pair, tmp_path)
    assert main([str(pair.after), "--plan", str(plan), "--cell", str(cell)]) == 1
    result = load(plan.parent / "inspection.json")
    assert result["rework"]["status"] == "released" and result["upload"]["sent"]
    sent = sorted(p.name for p in root.iterdir())
    assert sent == sorted(Path(p["path"]).name for p in result["programs"])
    for f in root.iterdir():
        f.unlink()
    held = ["--set", "check.reach.min_clearance_mm=400"]
    assert main([str(pair.after), "--plan", str(plan), "--cell", str(cell), *held]) == 1
    result = load(plan.parent / "inspection.json")
    rework = result["rework"]
    assert rework["status"] == "held" and "gun clearance" in " ".join(rework["reasons"])
    assert not result["upload"]["sent"] and "held" in result["upload"]["reason"]
    assert list(root.iterdir()) == []
    assert any("rework programs are held" in r for r in result["reasons"])
    for p in result["programs"]:
        assert not p["released"]
        path = plan.parent / p["path"]
        # the mark is on the first line the language takes a comment on (FANUC: /MN line 1)
        head = "\n".join(path.read_text().split("/MN", 1)[-1].splitlines()[:3])
        assert path.name.endswith(UNMARKED_SUFFIX) or "NOT FOR PRODUCTION" in head
    names = {p.name for p in (plan.parent / "rework" / "programs").iterdir()}
    assert names == {Path(p["path"]).name for p in result["programs"]}  # none left over


def test_the_page_is_written_and_links_the_plan(inspected: dict, pair: Pair) -> None:
    html = (pair.plan.parent / "inspection.html").read_text()
    assert "inspection.html" in inspected["outputs"]
    assert 'href="report.html"' in html and 'id="status-badge" data-status="rework"' in html
    for kind in ("gap", "thin", "offset", "excess"):
        assert f"<td>{kind}</td>" in html
    assert html.index("<td>gap</td>") < html.index("<td>excess</td>")  # by severity
    assert "mm²" in html and 'id="legend"' in html
