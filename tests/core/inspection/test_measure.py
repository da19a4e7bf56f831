"""The measurement against the bead truth of a simulated pair, and the defects it finds."""

from __future__ import annotations

import numpy as np

from gluekit.inspection.result import InspectionResult

from ._inspect_pair import Pair, plan_s, truth_seam

#: Stations this close to a defect's end or a seam's end are not "clean".
END_MM = 3.0


def _matched(seam: dict, truth: dict) -> tuple[dict, np.ndarray, np.ndarray]:
    """The truth seam of a plan seam, and per plan station its truth station and whether
    it is clean (a bead as planned, away from defect and seam ends)."""
    st = seam["stations"]
    xyz, s = np.array(st["xyz"]), np.array(st["s_mm"])
    t = truth_seam(truth, xyz)
    txyz = np.array(t["stations"]["xyz"])
    ts = np.array(t["stations"]["s_mm"])
    d = np.linalg.norm(txyz[:, None, :] - xyz[None, :, :], axis=2)
    idx = np.argmin(d, axis=0)
    clean = (d[idx, np.arange(len(s))] < 1.0) & (s > END_MM) & (s < s[-1] - END_MM)
    for df in truth["defects"]:
        if df["seam"] == t["id"]:
            inside = (ts[idx] > df["s0_mm"] - END_MM) & (ts[idx] < df["s1_mm"] + END_MM)
            clean &= ~inside
    return t, idx, clean


def _values(seam: dict, key: str) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in seam["stations"][key]], float)


def test_inspection_json_is_the_model(inspected: dict) -> None:
    model = InspectionResult.model_validate(inspected)
    assert model.schema_ == "gluekit.inspection/1" and model.status == "rework"
    assert model.registration is not None and model.registration.reference == "before"
    assert not model.registration.moved and model.registration.rms_mm < 0.05
    for seam in model.seams:
        s = np.array(seam.stations.s_mm)
        assert np.diff(s).max() <= 1.0 + 1e-6 and seam.frame == "scan"


def test_legs_area_and_offset_match_the_truth(inspected: dict, pair: Pair) -> None:
    """Clean stretches: skin leg ≤ 0.1 mm RMS, wall leg ≤ 0.15 mm RMS, area ≤ 5 % RMS;
    the bead laid 2 mm off the corner: its offset within 0.2 mm at every station."""
    errs: dict[str, list[np.ndarray]] = {"skin": [], "wall": [], "area": []}
    for seam in inspected["seams"]:
        t, idx, clean = _matched(seam, pair.truth)
        tv = {k: np.array(t["stations"][k])[idx] for k in ("skin_leg_mm", "wall_leg_mm")}
        tv["area_mm2"] = np.array(t["stations"]["area_mm2"])[idx]
        assert np.array(seam["stations"]["present"])[clean].all()
        assert clean.sum() > 40
        errs["skin"].append(_values(seam, "skin_leg_mm")[clean] - tv["skin_leg_mm"][clean])
        errs["wall"].append(_values(seam, "wall_leg_mm")[clean] - tv["wall_leg_mm"][clean])
        true_area = tv["area_mm2"][clean]
        errs["area"].append((_values(seam, "area_mm2")[clean] - true_area) / true_area)
        mine = [d for d in pair.truth["defects"] if d["seam"] == t["id"]]
        for d in (d for d in mine if d["kind"] == "offset"):
            ts = np.array(t["stations"]["s_mm"])[idx]
            inner = (ts > d["s0_mm"] + END_MM) & (ts < d["s1_mm"] - END_MM)
            got = _values(seam, "offset_mm")[inner]
            assert np.abs(got - np.array(t["stations"]["offset_mm"])[idx][inner]).max() < 0.2
    rms = {k: float(np.sqrt(np.mean(np.concatenate(v) ** 2))) for k, v in errs.items()}
    assert rms["skin"] <= 0.1 and rms["wall"] <= 0.15 and rms["area"] <= 0.05, rms


def test_every_defect_kind_is_found_with_its_ends(inspected: dict, pair: Pair) -> None:
    """Each true defect: one found of its kind, both ends within 2 mm; nothing else."""
    found = 0
    for seam in inspected["seams"]:
        xyz, s = np.array(seam["stations"]["xyz"]), np.array(seam["stations"]["s_mm"])
        t = truth_seam(pair.truth, xyz)
        true = [d for d in pair.truth["defects"] if d["seam"] == t["id"]]
        assert len(seam["defects"]) == len(true), (seam["defects"], true)
        for d in true:
            ends = np.sort(plan_s(xyz, s, np.array([d["start_xyz"], d["end_xyz"]])))
            match = [f for f in seam["defects"] if f["kind"] == d["kind"]]
            assert len(match) == 1, (d, seam["defects"])
            got = np.array([match[0]["s0_mm"], match[0]["s1_mm"]])
            assert np.abs(got - ends).max() <= 2.0, (d["kind"], got, ends)
            found += 1
        assert seam["verdict"] == ("rework" if true else "pass")
    assert found == 4


def test_the_worst_values_and_volumes_are_right(inspected: dict, pair: Pair) -> None:
    by_kind = {d["kind"]: d for d in pair.truth["defects"]}
    got = {f["kind"]: f for s in inspected["seams"] for f in s["defects"]}
    assert abs(got["gap"]["worst"] - by_kind["gap"]["worst"]) <= 2.0  # its length, mm
    assert abs(got["thin"]["worst"] - by_kind["thin"]["worst"]) <= 0.1 * by_kind["thin"]["worst"]
    assert abs(got["offset"]["worst"] - by_kind["offset"]["worst"]) <= 0.3
    assert got["excess"]["rework"] == "manual" and got["gap"]["rework"] == "program"
    for seam in inspected["seams"]:
        t = truth_seam(pair.truth, np.array(seam["stations"]["xyz"]))
        assert abs(seam["volume_ml"] - t["volume_ml"]) <= 0.05 * t["volume_ml"]
        assert seam["planned_volume_ml"] > 0 and seam["planned_area_mm2"] > 0


def test_flow_correction_is_planned_over_measured(inspected: dict, pair: Pair) -> None:
    """The factor against the truth's: planned πr² over the seams' median true sections
    (stations with a bead, gaps and offset beads left out), weighted by their stations."""
    flow = inspected["flow_correction"]
    areas, weights = [], []
    for t in pair.truth["seams"]:
        st = t["stations"]
        s, keep = np.array(st["s_mm"]), np.array(st["present"])
        for d in pair.truth["defects"]:
            if d["seam"] == t["id"] and d["kind"] in ("gap", "offset"):
                keep &= ~((s >= d["s0_mm"]) & (s < d["s1_mm"]))
        areas.append(np.median(np.array(st["area_mm2"])[keep]))
        weights.append(keep.sum())
    expected = flow["planned_area_mm2"] / float(np.average(areas, weights=weights))
    assert abs(flow["factor"] - expected) <= 0.03 * expected
    assert flow["suggest"] == (abs(flow["factor"] - 1.0) > flow["tolerance"])
    assert flow["cell"] == "fanuc-m900ia"
