"""Every seam plugin builds from its declared example and names its kind."""

from __future__ import annotations

import pytest
from gluekit_plugins.extractors import corner, iss3d
from gluekit_plugins.fitters import bspline, principal_curve


@pytest.mark.parametrize("module", [corner, iss3d, bspline, principal_curve])
def test_plugin_builds_from_example(module):
    plug = module.plugin
    params = plug.params(**plug.example)
    assert plug.kind in ("extractor", "fitter")
    for name, field in plug.params.model_fields.items():
        assert field.description, name
    assert params == plug.params.model_validate(params.model_dump())


def test_params_reject_unknown_keys_and_bad_values():
    with pytest.raises(ValueError, match="min_wall"):
        corner.plugin.params(min_wall_mm=-1.0)
    with pytest.raises(ValueError, match="extra"):
        bspline.plugin.params(tolerance=0.1)
