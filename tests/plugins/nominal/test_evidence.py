"""Auto placement settled by what the seams do not carry: the skin outline and the
seams' cross-sections, measured from a synthetic cloud with known truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from gluekit_plugins.nominal._evidence import outside_mm, section_mismatch, summarize
from gluekit_plugins.nominal._files import load_layout
from gluekit_plugins.nominal.layout import NominalParams, plugin, symmetry

from gluekit.api import Cloud, NominalReport, RunContext
from tests.plugins.nominal._synth import (
    Z_SECTIONS,
    Deform,
    Design,
    found_curves,
    layout,
    random_rigid,
    rectangle,
    with_evidence,
    write_csv,
    z_cloud,
)

# Evenly spaced identical stringers, both seams steps: positions, normals and kinds
# map the design onto itself turned 180°, and a missing end stringer lets it shift.
EVEN = Design(
    centres=(-300.0, -150.0, 0.0, 150.0, 300.0),
    offsets=((10.0, 10.0),) * 5,
    length_mm=300.0,
    kinds=("step", "step"),
)


def _params(tmp_path: Path, outline: np.ndarray | None, sections: bool) -> NominalParams:
    lay = with_evidence(layout(EVEN, step_mm=2.0), outline, Z_SECTIONS if sections else {})
    path = write_csv(tmp_path / "design.csv", lay)
    return NominalParams.model_validate({"seams": str(path)})


def _run(params: NominalParams, curves: list, cloud: np.ndarray | None) -> NominalReport:
    ctx = RunContext(cloud=None if cloud is None else Cloud(cloud))
    return plugin.run(curves, params, ctx)


def _right(report: NominalReport, truth: dict[str, str]) -> bool:
    return report.tracker_from_part is not None and report.assignment == truth


def test_the_file_keeps_outline_and_sections(tmp_path: Path) -> None:
    outline = rectangle(EVEN.length_mm, -400.0, 560.0)
    _params(tmp_path, outline, True)
    lay = load_layout(tmp_path / "design.csv")
    assert np.allclose(lay.outline, outline)
    by = {s.id: (s.wall_mm, s.flange_mm, s.height_mm) for s in lay.seams}
    assert by["s02-left"] == Z_SECTIONS["left"] and by["s04-right"] == Z_SECTIONS["right"]


def test_summarize_measures_the_sections_and_the_skin_edge() -> None:
    tracker_from_part = random_rigid(np.random.default_rng(11))
    curves, truth = found_curves(EVEN, Deform(), tracker_from_part)
    cloud = z_cloud(EVEN, (-380.0, 380.0), tracker_from_part)
    ev = summarize(Cloud(cloud), curves)
    assert ev is not None
    for i, c in enumerate(curves):
        want = np.array(Z_SECTIONS[truth[c.seam_id].split("-")[1]])
        assert np.allclose(ev.sections[i], want, atol=1.1), (c.seam_id, ev.sections[i], want)
        other = Z_SECTIONS["left" if truth[c.seam_id].endswith("right") else "right"]
        assert section_mismatch(ev.sections[i], np.array(other))
        assert not section_mismatch(ev.sections[i], want)
    # the edge points are the scan's extent: inside a rectangle 5 mm larger, and some
    # within 3 mm of each long edge
    part = ev.moved(np.linalg.inv(tracker_from_part))
    larger = rectangle(EVEN.length_mm + 10.0, -385.0, 385.0) - [5.0, 0.0, 0.0]
    assert np.all(outside_mm(part, larger) < 0.0)
    assert np.sum(outside_mm(part, rectangle(EVEN.length_mm, -375.0, 375.0)) > 3.0) >= 20
    assert np.any(part[:, 1] < -377.0) and np.any(part[:, 1] > 377.0)
    assert len(part) <= 72 * 40


def test_sections_settle_a_turn_the_seams_leave_open(tmp_path: Path) -> None:
    tracker_from_part = random_rigid(np.random.default_rng(5))
    deform = Deform(bow_mm=(1.5, -2.0, 1.0, 2.5, -1.0), sag_mm=2.0)
    curves, truth = found_curves(EVEN, deform, tracker_from_part)
    cloud = z_cloud(EVEN, (-380.0, 380.0), tracker_from_part, deform=deform)
    without = _run(_params(tmp_path, None, False), curves, cloud)
    assert without.tracker_from_part is None
    assert "design is symmetric" in without.reasons[0]
    params = _params(tmp_path, None, True)
    assert symmetry(params) == ""  # the sections tell the turned design apart
    # no cloud: nothing to compare the sections with
    assert _run(params, curves, None).tracker_from_part is None
    report = _run(params, curves, cloud)
    assert _right(report, truth), report.reasons


def test_the_outline_settles_a_shift_and_a_turn_the_seams_leave_open(tmp_path: Path) -> None:
    # end stringer s04 missing; the skin is wider on the +y side, so a turn puts
    # scanned skin beyond the -y edge and a one-pitch shift beyond the +y edge
    tracker_from_part = random_rigid(np.random.default_rng(7))
    deform = Deform(bow_mm=(1.0, -2.0, 1.5, 2.0), sag_mm=2.0, drop=("s04-right", "s04-left"))
    curves, truth = found_curves(EVEN, deform, tracker_from_part)
    cloud = z_cloud(EVEN, (-380.0, 540.0), tracker_from_part, built=(0, 1, 2, 3), deform=deform)
    outline = rectangle(EVEN.length_mm, -400.0, 560.0)
    assert _run(_params(tmp_path, None, False), curves, cloud).tracker_from_part is None
    report = _run(_params(tmp_path, outline, False), curves, cloud)
    assert _right(report, truth), report.reasons
    assert report.missing == ("s04-right", "s04-left")


def test_a_cloud_that_contradicts_every_placement_is_refused(tmp_path: Path) -> None:
    # the design's outline is narrower than the scanned skin: every placement the
    # seams allow puts scanned skin beyond it
    tracker_from_part = random_rigid(np.random.default_rng(8))
    curves, _ = found_curves(EVEN, Deform(), tracker_from_part)
    cloud = z_cloud(EVEN, (-380.0, 380.0), tracker_from_part)
    report = _run(_params(tmp_path, rectangle(EVEN.length_mm, -320.0, 320.0), False), curves, cloud)
    assert report.tracker_from_part is None
    assert "the scan contradicts every placement" in report.reasons[0]
    assert "beyond the design's skin outline" in report.reasons[0]


def test_the_outline_overrules_a_shift_the_seams_prefer(tmp_path: Path) -> None:
    # four designed stringers, a fifth like them built at the +y end; the -y end one
    # bowed 5 mm: shifted one pitch (found s01-s04 on design s00-s03, the bowed one
    # left over) fits the found seams better than the truth, by more than the doubt
    # budget; the sections are alike; only the skin's edge tells
    four = Design(EVEN.centres[:4], EVEN.offsets[:4], EVEN.length_mm, kinds=EVEN.kinds)
    tracker_from_part = random_rigid(np.random.default_rng(9))
    deform = Deform(bow_mm=(5.0, 0.0, 0.0, 0.0), extra_centres=(300.0,))
    curves, truth = found_curves(four, deform, tracker_from_part)
    truth = {f: s for f, s in truth.items() if s.startswith("s")}  # the extra: unexpected
    cloud = z_cloud(EVEN, (-380.0, 380.0), tracker_from_part, deform=Deform(bow_mm=(5.0,)))
    lay = layout(four, step_mm=2.0)

    def run(outline: np.ndarray | None) -> NominalReport:
        path = write_csv(tmp_path / "four.csv", with_evidence(lay, outline, Z_SECTIONS))
        return _run(NominalParams.model_validate({"seams": str(path)}), curves, cloud)

    # seams and sections alone: the shift fits best, but the truth is a plausible
    # layout too (all found length matched at an RMS a 5 mm bow leaves): refused
    alone = run(None)
    assert alone.tracker_from_part is None and "shifted" in alone.reasons[0], alone.reasons
    report = run(rectangle(EVEN.length_mm, -400.0, 400.0))
    assert _right(report, truth), report.reasons
    assert set(report.unexpected) == {f for f in (c.seam_id for c in curves) if f not in truth}
    assert report.metrics["evidence_rejected"] >= 1
