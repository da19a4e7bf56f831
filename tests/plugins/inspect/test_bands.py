"""The crop to the seams' bands: every point within the radius of a corner, at its nearest
station over all seams (against a brute-force search), with or without threads and chunks."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from gluekit_plugins.inspect import _bands
from gluekit_plugins.inspect._bands import Bands
from gluekit_plugins.inspect._stations import Sections


def _seam(seam_id: str, y_mm: float, n: int, bend_mm: float) -> Sections:
    """A seam along x (1 mm stations) at height 0, offset ``y_mm``, bowed by ``bend_mm``."""
    s = np.arange(n, dtype=float)
    corner = np.stack([s, y_mm + bend_mm * np.sin(s / n * np.pi), np.zeros(n)], 1)
    tangent = np.gradient(corner, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    up = np.tile([0.0, 0.0, 1.0], (n, 1))
    side = np.cross(up, tangent)
    x_axis = -(up + side) / np.sqrt(2.0)
    y_axis = np.cross(tangent, x_axis)
    return Sections(
        seam_id, s, s / n, corner, tangent, up, side, side, up,
        corner - 10.0 * x_axis, x_axis, y_axis, 10.0,
    )  # fmt: skip


@pytest.mark.parametrize("chunk", [_bands.CHUNK, 997])
def test_every_band_point_at_its_nearest_station(
    chunk: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(_bands, "CHUNK", chunk)
    # two seams 3 mm apart (both sides of a web) and one far away
    seams = [_seam("a", 0.0, 120, 2.0), _seam("b", 3.0, 120, 2.0), _seam("c", 80.0, 60, 0.0)]
    rng = np.random.default_rng(5)
    points = np.concatenate(
        [
            rng.uniform([-30, -30, -20], [150, 110, 20], (40_000, 3)),  # around and beyond
            rng.uniform(-1e4, 1e4, (500, 3)),  # far outside the grid (clipped onto its edge)
        ]
    )
    radius = 13.0
    bands = Bands.around(seams, radius)
    corners = np.concatenate([s.corner for s in seams])
    owner = np.concatenate([np.full(len(s), k) for k, s in enumerate(seams)])
    first = np.cumsum([0, *(len(s) for s in seams)])
    d2 = ((points[:, None, :] - corners[None, :, :]) ** 2).sum(-1)  # brute force
    near = d2.argmin(1)
    inside = np.sqrt(d2.min(1)) <= radius
    with ThreadPoolExecutor(2) as pool:
        for got in (bands.crop(points), bands.crop(points, pool)):
            assert sum(len(a.station) for a in got) == int(inside.sum())
            for k, (sec, a) in enumerate(zip(seams, got, strict=True)):
                want = np.flatnonzero(inside & (owner[near] == k))
                want = want[np.argsort(near[want], kind="stable")]  # by station, scan order
                assert np.array_equal(a.station, near[want] - first[k])
                # the section coordinates place each point back where it was
                back = (
                    sec.view[a.station]
                    + a.along[:, None] * sec.tangent[a.station]
                    + a.x[:, None] * sec.x_axis[a.station]
                    + a.y[:, None] * sec.y_axis[a.station]
                )
                assert np.abs(back - points[want]).max() < 1e-9
                assert np.allclose(a.rho, np.hypot(a.x, a.y))
