"""The recipe's stage keys live in one leaf module (``gluekit.stages``)."""

from __future__ import annotations

import subprocess
import sys

from gluekit.overrides import apply_overrides
from gluekit.recipe import RECIPE_KEYS
from gluekit.stages import LIST_STAGES, SINGLE_STAGES, STAGE_KEYS


def test_every_stage_key_is_a_recipe_key_and_settable() -> None:
    assert set(STAGE_KEYS) == set(SINGLE_STAGES) | set(LIST_STAGES)
    assert set(STAGE_KEYS) <= set(RECIPE_KEYS)


def test_set_on_a_misspelt_inspect_stage_suggests_it() -> None:
    """``inspect`` was missing from the old copy of the keys in ``overrides``."""
    (problem,) = apply_overrides({"inspect": {"plugin": "bead_profile"}}, ["inspct.x=1"])
    assert "did you mean `inspect`" in problem.text


def test_stages_is_a_leaf() -> None:
    """Importing it pulls in no other gluekit module (no cycle can run through it)."""
    code = (
        "import sys, gluekit.stages; "
        "print(sorted(m for m in sys.modules if m.startswith('gluekit.')"
        " and m != 'gluekit.stages'))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
