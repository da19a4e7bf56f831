"""Per-seam acceptance on synthetic seams with known coverage, holes and end shortfalls."""

from __future__ import annotations

import numpy as np
import pytest

from gluekit.acceptance import (
    EndProbe,
    SeamAcceptance,
    judge_seams,
    longest_unsupported_mm,
    probe_radius_mm,
)
from gluekit.types import Cloud, Curve, FitStats, SeamPoints


def _line(length_mm: float, coverage: float = 1.0, gaps=(), max_mm: float = 0.02) -> Curve:
    """A straight seam along +x from the origin, skin normal +z, wall normal −y (wall at y>0)."""
    knots = np.array([0, 0, 1, 1.0])
    ctrl = np.array([[0, 0, 0], [length_mm, 0, 0.0]])
    n = np.array([[0, 0, 1.0], [0, 0, 1.0]])
    w = np.array([[0, -1, 0.0], [0, -1, 0.0]])
    return Curve(
        "s",
        "web",
        1,
        knots,
        ctrl,
        np.array([0, 1.0]),
        n,
        w,
        FitStats(0.01, max_mm, coverage, len(gaps)),
        gaps_mm=np.reshape(gaps, (-1, 2)),
    )


def _support(height_mm: float) -> SeamPoints:
    pts = np.array([[0, 0, 0], [1, 0, 0.0]])
    n = np.array([[0, 0, 1.0]] * 2)
    return SeamPoints("s", "web", pts, n, -np.eye(3)[[1, 1]], wall_height_mm=height_mm)


def _wall_cloud(x0: float, x1: float, height_mm: float, pitch: float = 0.5) -> Cloud:
    """Skin (z = 0, y < 0) and a wall face (y = 0) from x0 to x1, points every ``pitch``."""
    xs = np.arange(x0, x1, pitch)
    skin = np.array(
        [[x, y, 0.0] for x in np.arange(x0 - 40, x1 + 40, pitch) for y in np.arange(-10, 0, pitch)]
    )
    wall = np.array([[x, 0.0, z] for x in xs for z in np.arange(0.3, height_mm, pitch)])
    return Cloud(np.vstack([skin, wall]))


@pytest.mark.parametrize("short_mm", [0.0, 3.0, 12.0])
def test_end_shortfall_is_the_wall_seen_beyond_the_seam(short_mm: float) -> None:
    curve = _line(100.0 - short_mm)
    cloud = _wall_cloud(0.0, 100.0, 20.0)
    (v,) = judge_seams([curve], [_support(20.0)], cloud, SeamAcceptance())
    crit = {c.name: c for c in v.criteria}
    assert crit["end_shortfall"].value == pytest.approx(short_mm, abs=0.6)
    assert crit["end_shortfall"].passed == (short_mm <= 5.0)
    if short_mm > 5.0:
        assert "ends 1" in crit["end_shortfall"].text and "short" in crit["end_shortfall"].text


def test_a_low_steps_top_marks_its_stringer_where_the_face_is_unseen() -> None:
    xs, ys = np.arange(0, 100, 0.5), np.arange(0.4, 4, 0.5)  # flange top at z = 2, y > 0
    top = np.array([[x, y, 2.0] for x in xs for y in ys])
    skin = np.array([[x, y, 0.0] for x in np.arange(-40, 140, 0.5) for y in np.arange(-10, 0, 0.5)])
    (v,) = judge_seams(
        [_line(90.0)], [_support(2.0)], Cloud(np.vstack([skin, top])), SeamAcceptance()
    )
    assert {c.name: c.value for c in v.criteria}["end_shortfall"] == pytest.approx(10.0, abs=0.6)


def test_holes_merge_and_each_criterion_fails_with_its_reason() -> None:
    assert longest_unsupported_mm(np.array([[10, 14], [15, 20], [40, 41]])) == pytest.approx(10)
    curve = _line(100.0, coverage=0.4, gaps=[[10, 14], [15, 40]], max_mm=0.3)
    (v,) = judge_seams([curve], [_support(0.5)], None, SeamAcceptance())
    failed = {c.name for c in v.criteria if not c.passed}
    assert failed == {"coverage", "unsupported", "fit_residual", "wall_height"}
    text = " ".join(v.reasons())
    assert "only 40% of its length" in text and "30.0 mm bridged" in text
    assert "0.300 mm from the fitted curve" in text and "0.5 mm high" in text
    loose = SeamAcceptance(
        min_coverage=0.3, max_unsupported_mm=40, max_fit_residual_mm=0.5, min_wall_height_mm=0.2
    )
    assert judge_seams([curve], [_support(0.5)], None, loose)[0].passed


def test_end_probe_counts_the_same_wall_as_the_whole_cloud() -> None:
    """The probe keeps per end only the cubes about it (``probe_radius_mm``); on walls
    leaving random ends along random, slightly skewed frames, among clutter, every
    shortfall equals the one measured over the whole cloud (infinite radii)."""
    rng = np.random.default_rng(3)
    ends, frames, heights, parts = [], [], [], [rng.uniform(-400, 400, (20000, 3))]
    for _ in range(12):
        end = rng.uniform(-300, 300, 3)
        out, skin, wall = np.linalg.qr(rng.normal(size=(3, 3)))[0].T
        skin = skin + 0.05 * rng.normal(size=3)  # the end frame need not be orthogonal
        skin /= np.linalg.norm(skin)
        height = float(rng.choice([2.0, 4.0, 12.0]))
        run = rng.uniform(0.0, 70.0)  # the wall goes on this far past the end
        s = rng.uniform(0.0, run, 4000)
        h = rng.uniform(0.0, height, 4000)
        face = end + s[:, None] * out + h[:, None] * skin + rng.normal(0, 0.3, (4000, 1)) * wall
        ends.append(end)
        frames.append((out, skin, wall))
        heights.append(height)
        parts.append(face)
    cloud = Cloud(np.concatenate(parts))
    ends_a = np.array(ends)
    radii = np.array([probe_radius_mm(*f, h) for f, h in zip(frames, heights, strict=True)])
    near = EndProbe(cloud, ends_a, radii)
    whole = EndProbe(cloud, ends_a, np.full(len(ends), np.inf))
    got = [near.shortfall_mm(i, ends[i], *frames[i], heights[i]) for i in range(len(ends))]
    want = [whole.shortfall_mm(i, ends[i], *frames[i], heights[i]) for i in range(len(ends))]
    assert got == want
    assert sum(v > 10.0 for v in want) >= 6  # most ends do see a wall going on
    assert all(len(near.near[i]) < len(cloud) / 4 for i in range(len(ends)))
