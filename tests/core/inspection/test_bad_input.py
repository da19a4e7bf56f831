"""Bad input: each a one-line message naming the file; usage errors exit 2, an
inspection that cannot judge ends ``failed`` (exit 1) with its inspection.json."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from gluekit_plugins.loaders import ply

from gluekit.api import RunContext
from gluekit.inspection.cli import main

from ._inspect_pair import Pair, copy_plan, load, write_scan


def _one_line(text: str, *needles: str) -> None:
    lines = [line for line in text.strip().splitlines() if line.strip()]
    assert len(lines) == 1, lines
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def _edit_plan(plan: Path, **changes: object) -> None:
    data = json.loads(plan.read_text())
    for key, value in changes.items():
        target, _, field = key.partition("__")
        if field:
            data[target][field] = value
        else:
            data[key] = value
    plan.write_text(json.dumps(data))


def test_a_plan_with_no_seams_fails_naming_it(pair: Pair, tmp_path: Path) -> None:
    plan = copy_plan(pair, tmp_path)
    _edit_plan(plan, seams=[], status="failed", reasons=["extract: no seam found"])
    assert main([str(pair.after), "--plan", str(plan)]) == 1
    result = load(plan.parent / "inspection.json")
    assert result["status"] == "failed"
    _one_line(result["reasons"][0], str(plan), "no fitted seams", "no seam found")


def test_a_changed_plan_scan_stops_unless_before_is_given(
    pair: Pair, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    plan = copy_plan(pair, tmp_path)
    changed = tmp_path / "pair.ply"
    changed.write_bytes(pair.before.read_bytes() + b"\0")
    _edit_plan(plan, scan__path=str(changed))
    assert main([str(pair.after), "--plan", str(plan)]) == 1
    result = load(plan.parent / "inspection.json")
    assert result["status"] == "failed" and result["seams"] == []
    _one_line(result["reasons"][0], str(changed), "changed since the plan", "--before")
    assert "changed since the plan" in capsys.readouterr().out
    assert main([str(pair.after), "--plan", str(plan), "--before", str(pair.before)]) == 1
    result = load(plan.parent / "inspection.json")
    assert result["status"] == "rework" and result["before_scan"]["path"] == str(pair.before)


def test_a_missing_plan_scan_means_the_fitted_faces(pair: Pair, tmp_path: Path) -> None:
    plan = copy_plan(pair, tmp_path)
    _edit_plan(plan, scan__path=str(tmp_path / "gone.ply"))
    assert main([str(pair.after), "--plan", str(plan)]) == 1
    result = load(plan.parent / "inspection.json")
    assert result["before_scan"] is None and result["registration"]["reference"] == "faces"
    assert any("gone.ply" in m["text"] and m["level"] == "warning" for m in result["messages"])
    assert result["status"] == "rework"


def test_an_after_scan_in_metres_is_named(pair: Pair, tmp_path: Path) -> None:
    pts = ply.run(pair.after, ply.plugin.params(), RunContext()).points
    metres = write_scan(tmp_path / "pair-after-m.ply", pts / 1000.0)
    plan = copy_plan(pair, tmp_path)
    assert main([str(metres), "--plan", str(plan)]) == 1
    result = load(plan.parent / "inspection.json")
    assert result["status"] == "failed"
    _one_line(result["reasons"][0], str(metres), "looks like metres", "units: m")


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["AFTER", "--plan", "MISSING"], "no such plan"),
        (["GONE", "--plan", "PLAN"], "no such after-scan"),
        (["AFTER", "--plan", "NOTJSON"], "not a gluekit result.json"),
        (["AFTER", "--plan", "PLAN", "--set", "inspect.max_offset_mm=-1"], "inspect.max_offset_mm"),
        (["AFTER", "--plan", "PLAN", "--set", "inspect.bogus=1"], "inspect.bogus"),
        (["AFTER", "--plan", "PLAN", "--before", "GONE"], "no such before-scan"),
    ],
)
def test_bad_usage_exits_2_with_one_line(
    pair: Pair, tmp_path: Path, capsys: pytest.CaptureFixture, args: list[str], needle: str
) -> None:
    plan = copy_plan(pair, tmp_path)
    not_json = tmp_path / "result.json"
    not_json.write_text("{not json")
    names = {
        "AFTER": str(pair.after),
        "PLAN": str(plan),
        "MISSING": str(tmp_path / "nothing" / "result.json"),
        "GONE": str(tmp_path / "gone.ply"),
        "NOTJSON": str(not_json),
    }
    assert main([names.get(a, a) for a in args]) == 2
    err = capsys.readouterr().err
    _one_line(err, needle)
    assert not (plan.parent / "inspection.json").exists()
