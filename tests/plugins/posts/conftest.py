"""Shared builders: seams as B-spline curves with known normals, a calibration."""

from __future__ import annotations

import pytest
from gluekit_plugins.frames.bisector import plugin as bisector
from gluekit_plugins.process.bead import plugin as bead
from gluekit_testkit.curves import line_seam, make_ctx, ring_seam

from gluekit.api import Curve, RunContext


@pytest.fixture
def ctx() -> RunContext:
    return make_ctx()


@pytest.fixture
def curves() -> list[Curve]:
    return [
        line_seam("s00-left-web"),
        line_seam("s00-right-web", offset=(0, 80, 0)),
        ring_seam("boss"),
    ]


@pytest.fixture
def robot_paths(curves, ctx):
    scan = bisector.run(curves, bisector.params(travel_angle_deg=8.0), ctx)
    return bead.run(scan, bead.params(speed_mm_s=120.0, gun_on_lead_s=0.05), ctx)


@pytest.fixture(scope="session")
def sample_runs(tmp_path_factory):
    """``get(post)``: the sample panels run with ``post``'s sample cell (cached per post)."""
    from ._samples import run_samples

    cache: dict = {}

    def get(post: str):
        if post not in cache:
            cache[post] = run_samples(post, tmp_path_factory.mktemp(f"samples-{post}"))
        return cache[post]

    return get
