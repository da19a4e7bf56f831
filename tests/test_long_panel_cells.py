"""A panel longer than one arm's reach: held with one robot base, released with two robot
stations and with the robot on a linear track.

The simulated 2 m Z-stringer panel (low density, so this takes seconds) lies in front of
the sample FANUC cell's robot; from that one base both seam ends fail the reach check.
The two-station cell (recipes/cells/fanuc-m900ia-stations.yaml) seals each stretch from
the station whose reach passes with the best joint margin: one program per station,
each checked, and together they cover every seam end to end with overlapping beads. The
track cell (recipes/cells/fanuc-m900ia-track.yaml) seals each seam in stretches, the rail
standing still during each (E1 in every P[]), one program. The same rail coordinated with
the arm (``motion: continuous``, the cell made here from the track cell) seals each seam in
one piece, E1 moving with the gun.
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from gluekit_plugins.sim import PanelSpec, ScannerSpec, simulate_panel
from gluekit_plugins.sim.writers import write_ply
from gluekit_testkit.parsers import parse_ls
from gluekit_testkit.scans import in_the_sample_cell
from scipy.spatial import cKDTree

from gluekit.batch import run_batch
from gluekit.recipe import load_cell
from tests.test_end_to_end import densify

REPO = Path(__file__).resolve().parents[1]
CELLS = REPO / "recipes" / "cells"
SINGLE, STATIONS, TRACK = "fanuc-m900ia", "fanuc-m900ia-stations", "fanuc-m900ia-track"
MOVING, SLOW = "fanuc-m900ia-track-moving", "fanuc-m900ia-track-slow"
LENGTH_MM = 2000.0
STEP_MM = 0.02  # truth densified this finely

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    """The long panel planned for both cells in one batch (one front, two backs)."""
    scans = tmp_path_factory.mktemp("long-scans")
    scanner = ScannerSpec(line_pitch_mm=1.5, point_pitch_mm=0.4, gaps_per_pass=0.0)
    spec = PanelSpec.example("z", "flat", 1, LENGTH_MM, scanner=scanner)
    scan = simulate_panel(in_the_sample_cell(spec), seed=3)
    write_ply(scans / "panel.ply", scan.points)
    out = tmp_path_factory.mktemp("long-out")
    cells = [CELLS / f"{c}.yaml" for c in (SINGLE, STATIONS, TRACK)]
    folder = tmp_path_factory.mktemp("long-cells")
    moving = _moving_cell(folder / f"{MOVING}.yaml")
    cells += [moving, _moving_cell(folder / f"{SLOW}.yaml", SLOW, max_speed_mm_s=1.0)]
    # the Z recipe without its nominal layout: that is the sample z-flat's design, not this panel's
    data = yaml.safe_load((REPO / "recipes" / "z-stringer.yaml").read_text())
    data.pop("nominal", None)
    recipe = tmp_path_factory.mktemp("long-recipe") / "z-any.yaml"
    recipe.write_text(yaml.safe_dump(data))
    run_batch(scans, out, recipe=recipe, cell=cells)
    results = {p.parent.name: p.parent for p in out.glob("**/result.json")}
    return out, {"truth": scan.truth, "dirs": results, "moving_cell": moving}


def _moving_cell(path: Path, name: str = MOVING, **track: float) -> Path:
    """The track cell with the rail coordinated with the arm during each seam."""
    data = yaml.safe_load((CELLS / f"{TRACK}.yaml").read_text())
    data["name"] = name
    data["robot"]["track"].update(motion="continuous", **track)
    data["calibration"] = {k: str((CELLS / v).resolve()) for k, v in data["calibration"].items()}
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def result(planned, cell: str) -> dict:
    return json.loads((planned[1]["dirs"][cell] / "result.json").read_text())


def test_one_base_holds_the_long_panel_on_reach_alone(planned) -> None:
    r = result(planned, SINGLE)
    assert r["status"] == "held"
    assert [c["name"] for c in r["checks"]] == ["reach"] and not r["checks"][0]["passed"]
    assert all(not why.startswith("seam ") for why in r["reasons"]), r["reasons"]  # not acceptance
    assert all(not p["released"] for p in r["programs"])


def test_two_stations_release_it_with_one_checked_program_each(planned) -> None:
    r = result(planned, STATIONS)
    assert r["status"] == "released", r["reasons"]
    assert sorted(c["name"] for c in r["checks"]) == ["reach@a", "reach@b"]
    assert all(c["passed"] for c in r["checks"])
    names = sorted(p["name"] for p in r["programs"])
    assert names == ["PANEL_A", "PANEL_B"] and all(p["released"] for p in r["programs"])


def test_station_programs_cover_every_seam_with_overlap_in_their_own_frames(planned) -> None:
    """Each program's positions, mapped into the scan by its own station's calibration, lie
    on the true seams; together they cover each seam end to end, and where one station
    hands over to the other their stretches overlap by at least the cell's overlap."""
    cell = load_cell(CELLS / f"{STATIONS}.yaml")
    folder = planned[1]["dirs"][STATIONS] / "programs"
    seams = [np.asarray(s["points"]) for s in planned[1]["truth"]["seams"]]
    dense = [densify(p, STEP_MM) for p in seams]
    trees = [cKDTree(d) for d in dense]
    spans: dict[int, dict[str, tuple[float, float]]] = {k: {} for k in range(len(seams))}
    for station in cell.stations:
        listing = parse_ls((folder / f"PANEL_{station.name.upper()}.LS").read_bytes().decode())
        pts = np.array([p[:3, 3] for p in listing.positions.values()])
        scan_from_robot = np.linalg.inv(station.robot_from_tracker)
        pts = pts @ scan_from_robot[:3, :3].T + scan_from_robot[:3, 3]
        for k, tree in enumerate(trees):
            d, i = tree.query(pts)
            on = d < 0.1  # calibration error is 0.01 mm; the other seam is 28 mm away
            if on.any():
                s = i[on] * STEP_MM
                gaps = np.diff(np.sort(s))
                assert gaps.max() < 10.0, (station.name, k, gaps.max())  # one stretch
                spans[k][station.name] = (float(s.min()), float(s.max()))
    for k, by_station in spans.items():
        length = STEP_MM * (len(dense[k]) - 1)
        assert sorted(by_station) == ["a", "b"], by_station  # each seam shared
        (a0, a1), (b0, b1) = sorted(by_station.values())
        # end to end, as far as the extracted seam goes (it may stop a few mm short)
        assert a0 < 5.0 and b1 > length - 5.0, (k, by_station, length)
        assert a1 - b0 >= cell.station_overlap_mm, (k, by_station)


def test_the_track_cell_releases_it_in_stretches_each_at_one_rail_position(planned) -> None:
    """One released program; every P[] carries E1 within the rail's travel; each seam is
    sealed in stretches with one E1 each, which — the poses mapped into the scan by the
    cell's one calibration — lie on the true seam, cover it end to end and overlap."""
    r = result(planned, TRACK)
    assert r["status"] == "released", r["reasons"]
    assert [c["name"] for c in r["checks"]] == ["reach"] and r["checks"][0]["passed"]
    assert [p["name"] for p in r["programs"]] == ["PANEL"] and r["programs"][0]["released"]
    cell = load_cell(CELLS / f"{TRACK}.yaml")
    track = cell.robot.track
    text = (planned[1]["dirs"][TRACK] / "programs" / "PANEL.LS").read_bytes().decode()
    listing = parse_ls(text)
    e1 = {n: ext["E1"] for n, ext in listing.external.items()}
    assert len(e1) == len(listing.positions)  # every position
    assert all(track.range_mm[0] <= v <= track.range_mm[1] for v in e1.values())
    scan_from_robot = np.linalg.inv(cell.calibration["robot_from_tracker"])
    seams = [densify(np.asarray(s["points"]), STEP_MM) for s in planned[1]["truth"]["seams"]]
    trees = [cKDTree(d) for d in seams]
    stretches: dict[int, list[tuple[float, float]]] = {k: [] for k in range(len(seams))}
    for value in sorted(set(e1.values())):
        names = [n for n, v in e1.items() if v == value]
        pts = np.array([listing.positions[n][:3, 3] for n in names])
        pts = pts @ scan_from_robot[:3, :3].T + scan_from_robot[:3, 3]
        for k, tree in enumerate(trees):
            d, i = tree.query(pts)
            if (d < 0.1).any():
                s = np.sort(i[d < 0.1] * STEP_MM)
                assert np.diff(s).max() < 10.0, (value, k)  # one stretch per rail position
                stretches[k].append((float(s[0]), float(s[-1])))
    for k, spans in stretches.items():
        spans.sort()
        length = STEP_MM * (len(seams[k]) - 1)
        assert len(spans) >= 2, spans  # the panel is longer than one stretch
        assert spans[0][0] < 5.0 and spans[-1][1] > length - 5.0, (k, spans, length)
        for (_, end), (start, _) in itertools.pairwise(spans):
            assert end - start >= track.overlap_mm, (k, spans)


def _speeds(text: str) -> dict[str, float]:
    """P[] name → programmed TCP speed (mm/s) of the linear move to it."""
    import re

    return {m[1]: float(m[2]) for m in re.finditer(r"L P\[(\d+)\] (\d+(?:\.\d*)?)mm/sec", text)}


def test_the_coordinated_track_seals_each_seam_in_one_piece_with_e1_moving(planned) -> None:
    """Each seam — which the rail standing still cannot seal in one piece (the stop-and-seal
    cell needs two stretches or more) — is one path of the one released program: its
    positions lie on the true seam end to end, E1 varies monotonically along it within the
    travel, and the rail's speed at the programmed TCP speed stays within its top speed."""
    r = result(planned, MOVING)
    assert r["status"] == "released", r["reasons"]
    assert [c["name"] for c in r["checks"]] == ["reach"] and r["checks"][0]["passed"]
    assert [p["name"] for p in r["programs"]] == ["PANEL"] and r["programs"][0]["released"]
    cell = load_cell(planned[1]["moving_cell"])
    track = cell.robot.track
    assert track.motion == "continuous"
    stops = parse_ls((planned[1]["dirs"][TRACK] / "programs" / "PANEL.LS").read_bytes().decode())
    text = (planned[1]["dirs"][MOVING] / "programs" / "PANEL.LS").read_bytes().decode()
    listing = parse_ls(text)
    e1 = {n: ext["E1"] for n, ext in listing.external.items()}
    assert len(e1) == len(listing.positions)
    scan_from_robot = np.linalg.inv(cell.calibration["robot_from_tracker"])
    seams = [densify(np.asarray(s["points"]), STEP_MM) for s in planned[1]["truth"]["seams"]]
    speeds = _speeds(text)
    names = sorted(listing.positions, key=int)
    pts = np.array([listing.positions[n][:3, 3] for n in names])
    scan = pts @ scan_from_robot[:3, :3].T + scan_from_robot[:3, 3]
    e = np.array([e1[n] for n in names])
    for k, seam in enumerate(seams):
        d, i = cKDTree(seam).query(scan)
        on = np.flatnonzero(d < 0.1)
        # the stop-and-seal plan needed several rail positions for this seam
        d_stop, _ = cKDTree(seam).query(
            np.array([p[:3, 3] for p in stops.positions.values()]) @ scan_from_robot[:3, :3].T
            + scan_from_robot[:3, 3]
        )
        on_stop = [n for n, dd in zip(stops.positions, d_stop, strict=True) if dd < 0.1]
        assert len({stops.external[n]["E1"] for n in on_stop}) >= 2
        # one piece: consecutive P[]s from the seam's start to its end
        assert np.all(np.diff(on) == 1), k
        s = i[on] * STEP_MM
        length = STEP_MM * (len(seam) - 1)
        assert min(s[0], s[-1]) < 5.0 and max(s[0], s[-1]) > length - 5.0, (k, s[[0, -1]])
        rail = e[on]
        step = np.diff(rail)
        assert np.all(step >= -1e-3) or np.all(step <= 1e-3), k  # monotone
        assert np.ptp(rail) > 100.0, k  # the rail really moves along the seam
        assert track.range_mm[0] <= rail.min() and rail.max() <= track.range_mm[1]
        dist = np.linalg.norm(np.diff(pts[on], axis=0), axis=1)
        v = np.array([speeds[names[j]] for j in on[1:]])
        moving = dist > 0.01
        rate = np.abs(step[moving]) * v[moving] / dist[moving]
        assert rate.max() <= track.max_speed_mm_s + 1e-6, (k, rate.max())


def test_a_rail_too_slow_to_follow_the_gun_falls_back_to_stop_and_seal(planned) -> None:
    """At 1 mm/s no rail curve keeps up with the gun: each seam is sealed stop-and-seal, with
    a warning, and the program is the stop-and-seal cell's, line for line (its header's
    creation time aside)."""
    r = result(planned, SLOW)
    assert r["status"] == "released", r["reasons"]
    warned = [
        m["text"] for m in r["messages"] if "cannot be sealed with the track moving" in m["text"]
    ]
    assert len(warned) == len(planned[1]["truth"]["seams"]), warned
    assert all("top speed is 1 mm/s" in w for w in warned)

    def lines(cell: str) -> list[str]:
        text = (planned[1]["dirs"][cell] / "programs" / "PANEL.LS").read_bytes().decode()
        return [ln for ln in text.splitlines() if not ln.startswith(("CREATE", "MODIFIED"))]

    assert lines(SLOW) == lines(TRACK)
