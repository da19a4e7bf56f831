"""Fixtures of the inspection tests (helpers: ``_inspect_pair``)."""

from __future__ import annotations

import pytest

from ._inspect_pair import Pair, make_pair, pair_spec


@pytest.fixture(scope="session")
def pair(tmp_path_factory: pytest.TempPathFactory) -> Pair:
    return make_pair(tmp_path_factory.mktemp("pair"), pair_spec())


@pytest.fixture(scope="session")
def inspected(pair: Pair) -> dict:
    """inspection.json of the pair, inspected with the plan's recipe and cell."""
    from gluekit.inspection.run import inspect_scan

    return inspect_scan(pair.after, pair.plan)
