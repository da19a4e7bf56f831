"""The corner extractor's station type: shapes checked, sets joined and reordered whole."""

from __future__ import annotations

import numpy as np
import pytest
from gluekit_plugins.extractors._stations import Stations


def _stations(k: int, chain: int, toward: bool) -> Stations:
    s = np.arange(k, dtype=float)
    side = np.tile([0.0, 1.0, 0.0], (k, 1)) if toward else None
    return Stations(np.c_[s, 2 * s], np.full(k, chain), s, np.full(k, 4.0), side)


def test_a_field_of_the_wrong_length_is_refused():
    with pytest.raises(ValueError, match="wall_window_mm"):
        Stations(np.zeros((3, 2)), np.zeros(3, np.int64), np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="toward"):
        Stations(np.zeros((3, 2)), np.zeros(3, np.int64), np.zeros(3), np.zeros(3), np.zeros(3))


def test_concat_then_take_keeps_each_station_whole():
    both = Stations.concat([_stations(3, 0, True), _stations(2, 1, True)])
    assert len(both) == 5 and both.chain.tolist() == [0, 0, 0, 1, 1]
    back = both.take(np.array([4, 0]))
    assert back.chain.tolist() == [1, 0]
    np.testing.assert_array_equal(back.uv, [[1.0, 2.0], [0.0, 0.0]])
    assert back.toward is not None and back.toward.shape == (2, 3)
    assert len(Stations.concat([])) == 0


def test_sets_with_and_without_a_wall_side_do_not_mix():
    with pytest.raises(ValueError, match="wall side"):
        _stations(3, 0, True).extended(_stations(2, 1, False))


def test_search_grid_is_the_raster_coarsened():
    # corner._scene makes the fits' 2 mm grid from the 1 mm raster's cell indices:
    # the same as making it from the points when the corners and cells agree
    from gluekit_plugins.extractors import corner
    from gluekit_plugins.extractors._chains import PointGrid

    assert corner.SEARCH_FACTOR * corner.CELL_MM == corner.SEARCH_CELL_MM
    assert corner.RASTER_MARGIN_CELLS * corner.CELL_MM == corner.SEARCH_CELL_MM
    rng = np.random.default_rng(3)
    q = np.c_[rng.uniform(-300, 300, (20000, 2)), rng.uniform(-2, 110, 20000)]
    raster = PointGrid.of(q, corner.CELL_MM, margin=corner.RASTER_MARGIN_CELLS)
    made = PointGrid.of(q, corner.SEARCH_CELL_MM)
    coarse = raster.coarser(corner.SEARCH_FACTOR)
    assert np.array_equal(coarse.flat, made.flat) and np.array_equal(coarse.shape, made.shape)
    assert np.array_equal(coarse.base, made.base)
