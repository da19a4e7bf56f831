"""Defect stretches from station flags: ends halfway between stations, merging, holes."""

from __future__ import annotations

import numpy as np
from gluekit_plugins.inspect._defects import Limits, find_defects, stretches, volume_ml


def _limits(**kw: float) -> Limits:
    base = {
        "area_min_mm2": 5.0,
        "area_max_mm2": 12.0,
        "skin_leg_min_mm": None,
        "skin_leg_max_mm": None,
        "max_offset_mm": 0.5,
        "max_gap_mm": 0.0,
        "min_defect_mm": 2.0,
        "merge_mm": 2.0,
        "end_margin_mm": 1.0,
    }
    return Limits(**{**base, **kw})  # type: ignore[arg-type]


def _stations(n: int = 101) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    s = np.linspace(0.0, 100.0, n)
    xyz = np.stack([s, np.zeros(n), np.zeros(n)], axis=1)
    values = {
        "area_mm2": np.full(n, 8.0),
        "skin_leg_mm": np.full(n, 4.5),
        "wall_leg_mm": np.full(n, 2.0),
        "offset_mm": np.zeros(n),
    }
    return s, xyz, values


def test_a_run_ends_halfway_to_the_next_station() -> None:
    s = np.arange(10.0)
    flag = np.zeros(10, bool)
    flag[3:6] = True
    assert stretches(flag, s, 0.0) == [(3, 5, 2.5, 5.5)]
    flag[7] = True  # 1 mm after the first ends: merged when merge_mm allows
    assert stretches(flag, s, 2.0) == [(3, 7, 2.5, 7.5)]
    assert len(stretches(flag, s, 0.5)) == 2


def test_defects_of_every_kind_with_their_worst_values() -> None:
    s, xyz, v = _stations()
    present, observed = np.ones(len(s), bool), np.ones(len(s), bool)
    present[10:15] = False
    v["area_mm2"][30:40] = np.linspace(4.0, 3.0, 10)
    v["area_mm2"][50:55] = 13.0
    v["offset_mm"][70:80] = 2.0
    v["area_mm2"][90] = 4.0  # one station: shorter than min_defect_mm
    for k in v:
        v[k][~present] = 0.0
    found = find_defects("s", s, xyz, v, observed, present, _limits())
    got = [(d.kind, d.s0_mm, d.s1_mm, round(d.worst, 3)) for d in found]
    assert got == [
        ("gap", 9.5, 14.5, 5.0),
        ("thin", 29.5, 39.5, 3.0),
        ("excess", 49.5, 54.5, 13.0),
        ("offset", 69.5, 79.5, 2.0),
    ]
    assert np.allclose(found[0].start_xyz, [9.5, 0, 0]) and found[0].limit == 0.0


def test_unseen_stations_carry_a_defect_through_and_volume_interpolates() -> None:
    s, xyz, v = _stations()
    present, observed = np.ones(len(s), bool), np.ones(len(s), bool)
    present[20:30] = False
    observed[24:27] = False
    for k in v:
        v[k][20:30] = 0.0
        v[k][24:27] = np.nan
    found = find_defects("s", s, xyz, v, observed, present, _limits())
    assert [(d.kind, d.s0_mm, d.s1_mm) for d in found] == [("gap", 19.5, 29.5)]
    assert np.isclose(volume_ml(s, v["area_mm2"], observed), 0.72)  # 8 mm² × 89 mm + 2 ramps


def test_no_defect_on_a_clean_seam_and_ends_are_not_judged() -> None:
    s, xyz, v = _stations()
    present, observed = np.ones(len(s), bool), np.ones(len(s), bool)
    present[0] = False  # the seam's first station: within end_margin_mm
    v["area_mm2"][0] = 0.0
    assert find_defects("s", s, xyz, v, observed, present, _limits()) == []


def test_a_bead_thinning_out_at_a_gap_is_part_of_the_gap() -> None:
    s, xyz, v = _stations()
    present, observed = np.ones(len(s), bool), np.ones(len(s), bool)
    present[40:50] = False
    for k in v:
        v[k][40:50] = 0.0
    v["area_mm2"][50:53] = 2.0  # 3 mm of tapering bead after the gap
    v["area_mm2"][70:75] = 2.0  # 5 mm thin elsewhere: a defect
    found = find_defects("s", s, xyz, v, observed, present, _limits())
    assert [(d.kind, d.s0_mm, d.s1_mm) for d in found] == [
        ("gap", 39.5, 49.5),
        ("thin", 69.5, 74.5),
    ]
