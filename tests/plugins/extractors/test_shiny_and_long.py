"""The corner extractor on shiny parts (ghosts, mixed points) and long panels' chains."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.extractors import _chains
from gluekit_plugins.extractors.corner import plugin as corner
from gluekit_plugins.fitters.bspline import plugin as bspline
from gluekit_plugins.sim import PanelSpec, ScannerSpec, SkinSpec, StringerSpec, simulate_panel
from gluekit_plugins.sim.nominal import distance_to_polyline

from gluekit.api import Cloud, RunContext


def _fragment(u0: float, u1: float, v: float, bend: tuple[float, float] = (0.0, 0.0)):
    """A thin fragment of 1 mm cells from u0 to u1 at lateral v, its first and last
    30 mm bent off that line by these slopes (1 mm cells leave such end slopes)."""
    u = np.arange(float(u0), float(u1), 1.0)
    lat = np.full(len(u), float(v))
    head, tail = u < u0 + 30.0, u > u1 - 30.0
    lat[head] += bend[0] * (u[head] - (u0 + 30.0))
    lat[tail] += bend[1] * (u[tail] - (u1 - 30.0))
    uv = np.c_[u, lat]
    centre = uv.mean(0)
    d = np.linalg.svd(uv - centre, full_matrices=False)[2][0]
    d = d if d[0] > 0 else -d
    s = (uv - centre) @ d
    return _chains.Fragment(uv, centre, d, float(s.min()), float(s.max()))


def test_two_feet_side_by_side_are_never_one_chain():
    # the two feet of one L, 29 mm apart, each cut along a 2.4 m stringer
    # (fullsize-2400x8's s03): one foot's piece ends 723 mm before the other's next one
    # starts, and carried that far, their ends' slopes met: one chain, both seams lost
    left = [_fragment(-1200, -870, -70), _fragment(-860, -252, -70, (0.0, -0.02)),
            _fragment(-240, 1200, -70)]  # fmt: skip
    right = [_fragment(-1200, 455, -99), _fragment(471, 1200, -99, (-0.02, 0.0))]
    chains = _chains.chains(left + right)
    assert sorted(len(c) for c in chains) == [2, 3]
    for c in chains:
        assert np.ptp([np.median(f.uv[:, 1]) for f in c]) < 1.0


def test_one_seam_cut_by_short_gaps_is_one_chain():
    pieces = [_fragment(0, 100, 5.0), _fragment(104, 300, 5.3), _fragment(297, 500, 5.1)]
    assert len(_chains.chains(pieces)) == 1


def _shiny_panel(seed: int, **scanner) -> PanelSpec:
    """Z + hat on a fuselage skin (R 2 m), 160 mm long, with shiny-part artefacts."""
    strs = (StringerSpec(profile="z", bow_mm=1.0), StringerSpec(profile="hat", bow_mm=-1.0))
    return PanelSpec(
        skin=SkinSpec(shape="cylinder", length_mm=160.0, hoop_radius_mm=2000.0, margin_mm=90.0),
        stringers=strs,
        stringer_pitch_mm=160.0,
        scanner=ScannerSpec(range_sigma_mm=0.025, **scanner),
        seed=seed,
    )


def _run(spec: PanelSpec) -> tuple[list, dict, RunContext]:
    """The scan's seams (bspline curves sampled every 0.5 mm), truth and messages."""
    scan = simulate_panel(spec)
    ctx = RunContext()
    seams = corner.run(Cloud(scan.points), corner.params(min_wall_mm=1.5), ctx)
    curves = [bspline.run(s, bspline.params(), ctx).sample(0.5)[2] for s in seams]
    return curves, scan.truth, ctx


def _errors(found: list[np.ndarray], truth: dict) -> tuple[list[float], np.ndarray]:
    """Per true seam, the share of its points within 0.5 mm of a found curve; the
    distances of the curves' samples from the nearest true seam (mm)."""
    lines = [np.array(t["points"]) for t in truth["seams"]]
    recall = [
        float(np.mean(np.min([distance_to_polyline(t, s) for s in found], axis=0) < 0.5))
        for t in lines
    ]
    d = np.concatenate([np.min([distance_to_polyline(s, t) for t in lines], 0) for s in found])
    return recall, d


@pytest.mark.parametrize(
    ("scanner", "rms_mm", "p95_mm"),
    [({"ghost_fraction": 0.12}, 0.02, 0.03), ({"mixed_edge_fraction": 0.5}, 0.05, 0.1)],
    ids=["ghosts", "mixed"],
)
def test_seams_survive_shiny_part_artefacts_and_are_reported(scanner, rms_mm, p95_mm):
    # 12 % of the points near every corner moved 0.2-1.5 mm behind a face in dense
    # clusters once made the skin model dive under the skin and every seam vanish;
    # mixed points hanging from the steps' top edges leaned the walls 40° (at the
    # stringers' ends, where a wall's few points are mixed with them, errors stay
    # larger: up to ~0.6 mm over the last few mm of this 160 mm panel)
    found, truth, ctx = _run(_shiny_panel(5, **scanner))
    recall, d = _errors(found, truth)
    assert min(recall) > 0.95, recall
    assert np.sqrt(np.mean(d**2)) < rms_mm
    assert np.percentile(d, 95) < p95_mm
    assert any("looks contaminated" in m.text for m in ctx.messages)


def test_clean_scan_reports_no_contamination(z_flat):
    assert not any("contaminated" in m.text for m in z_flat.ctx.messages)


def test_fits_in_two_processes_equal_one_call(z_flat, monkeypatch):
    from gluekit_plugins.extractors import _parallel

    cloud = Cloud(z_flat.scan.points)
    monkeypatch.setattr(_parallel, "MIN_SPLIT_STATIONS", 0)
    monkeypatch.setattr(_parallel, "workers", lambda: 2)
    two = corner.run(cloud, corner.params(), RunContext())
    monkeypatch.setattr(_parallel, "workers", lambda: 1)
    one = corner.run(cloud, corner.params(), RunContext())
    assert [s.id for s in two] == [s.id for s in one]
    for a, b in zip(two, one, strict=True):
        assert a.points.tobytes() == b.points.tobytes()
        assert a.wall_normals.tobytes() == b.wall_normals.tobytes()


def test_chains_near_each_other_fit_in_one_group():
    from gluekit_plugins.extractors._parallel import groups
    from gluekit_plugins.extractors._stations import Stations

    # chains 0/1 are 12 mm apart (a narrow stringer's seams), 2 and 3 far from all
    u = np.arange(0.0, 500.0)
    uv = np.concatenate([np.c_[u, np.full_like(u, v)] for v in (0.0, 12.0, 200.0, 400.0)])
    chain = np.repeat(np.arange(4), len(u))
    st = Stations(uv, chain, np.tile(u, 4), np.full(len(uv), 4.0))
    parts = groups(st, 2)
    assert sorted(len(p) for p in parts) == [1000, 1000]
    together = [set(np.unique(chain[p])) for p in parts]
    assert {0, 1} in together


def _cells(uv: np.ndarray) -> np.ndarray:
    """(M, 2) raster cell indices of 1 mm cells under the points uv (M, 2) mm."""
    return np.unique(np.floor(uv).astype(np.int64), axis=0)


def test_two_seams_bridged_at_one_end_stay_two_fragments():
    # fullsize-6000x12: a foot line along the skin's cut end joined neighbouring seams
    # 114 and 137 mm apart into one component over 6 m, no thin line: all of both
    # seams' foot cells were dropped (recall 0.87, three seams not found at all)
    u = np.arange(0.0, 800.0, 0.5)
    bow = 2.0 * np.sin(np.pi * u / 800.0)  # a seam bowed 2 mm spreads over bins
    a = np.c_[u, 100.0 + bow]
    b = np.c_[u, 220.0 - bow]
    v = np.arange(100.0, 220.0, 0.5)
    bridge = np.c_[np.full(len(v), 799.0), v]  # across, at the panel's end
    cells = _cells(np.concatenate([a, b, bridge]))
    frags = _chains.fragments(cells, np.zeros(2), 1.0, 10.0, 1.5)
    assert len(frags) == 2
    for frag, line in zip(sorted(frags, key=lambda f: f.centre[1]), (a, b), strict=True):
        assert frag.hi_mm - frag.lo_mm > 780.0  # the whole seam
        assert np.max(distance_to_polyline(np.c_[frag.uv, np.zeros(len(frag.uv))],
                                       np.c_[line, np.zeros(len(line))])) < 1.5  # fmt: skip


def test_a_blob_of_foot_cells_stays_refused():
    # a wide patch of cells in the foot band's height (a sloped surface) is no seam
    g = np.stack(np.meshgrid(np.arange(0.0, 200.0), np.arange(0.0, 40.0)), -1).reshape(-1, 2)
    assert _chains.fragments(g.astype(np.int64), np.zeros(2), 1.0, 10.0, 1.5) == []
