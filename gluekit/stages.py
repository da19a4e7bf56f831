"""The recipe's stage keys, once: the leaf module ``recipe``, ``overrides`` and
``run_result`` read them from (it imports nothing, so none of them imports another
for a name).

Single stages hold one plugin mapping, list stages a list of them; each key maps to
the plugin kind it names (``gluekit.plugin.KINDS``).
"""

from __future__ import annotations

#: Recipe key → plugin kind, for the stages that hold one plugin, in pipeline order.
SINGLE_STAGES = {
    "load": "loader",
    "extract": "extractor",
    "fit": "fitter",
    "nominal": "nominal",
    "frames": "frames",
    "process": "process",
    "inspect": "inspect",
}
#: Recipe key → plugin kind, for the stages that hold a list of plugins.
LIST_STAGES = {"filters": "filter", "checks": "check", "reports": "report"}
#: Every recipe key a parameter can be set on (single stages, then list stages).
STAGE_KEYS = (*SINGLE_STAGES, *LIST_STAGES)
#: The plugin a stage gets when its mapping names none.
DEFAULT_PLUGINS = {"nominal": "layout"}
#: Old recipe keys still read, old → new (in recipes and in ``--set``).
RENAMED_KEYS = {"check": "checks", "report": "reports"}
