"""One call signature per plugin kind, as a Protocol, checked when a plugin is registered.

``Plugin.run`` is typed ``Callable[..., Any]`` because one dataclass declares every kind;
the contract of each kind lives here instead. The Protocols document the types (and let a
type checker verify a plugin written as ``run: LoaderRun = ...``); ``signature_problem``
checks at registration what can be checked without running the plugin: that ``run`` takes
the kind's positional arguments (the orchestrator passes them by position) and nothing
else that is required, and that ``params`` is a ``Params`` subclass. A third-party plugin
that fails is refused with its entry point named, as pluggy refuses a hook
implementation whose arguments its spec does not know.
"""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from gluekit.plugin import Params, Plugin, RunContext, ScanState
    from gluekit.types import (
        CheckReport,
        Cloud,
        Curve,
        Inspection,
        InspectionJob,
        NominalReport,
        Program,
        SeamPoints,
        ToolPath,
    )


class LoaderRun(Protocol):
    def __call__(self, path: Path, params: Params, ctx: RunContext) -> Cloud: ...


class FilterRun(Protocol):
    def __call__(self, cloud: Cloud, params: Params, ctx: RunContext) -> Cloud: ...


class ExtractorRun(Protocol):
    def __call__(self, cloud: Cloud, params: Params, ctx: RunContext) -> list[SeamPoints]: ...


class FitterRun(Protocol):
    def __call__(self, seam: SeamPoints, params: Params, ctx: RunContext) -> Curve: ...


class NominalRun(Protocol):
    """Found curves (scan frame) against the design; may read ``ctx.cloud`` (filtered)."""

    def __call__(self, curves: list[Curve], params: Params, ctx: RunContext) -> NominalReport: ...


class FramesRun(Protocol):
    def __call__(self, curves: list[Curve], params: Params, ctx: RunContext) -> list[ToolPath]: ...


class ProcessRun(Protocol):
    def __call__(
        self, paths: list[ToolPath], params: Params, ctx: RunContext
    ) -> list[ToolPath]: ...


class PostRun(Protocol):
    def __call__(self, paths: list[ToolPath], params: Params, ctx: RunContext) -> Program: ...


class CheckRun(Protocol):
    def __call__(
        self, paths: list[ToolPath], programs: list[Program], params: Params, ctx: RunContext
    ) -> CheckReport: ...


class ReportRun(Protocol):
    def __call__(self, state: ScanState, params: Params, ctx: RunContext) -> list[str]: ...


class UploaderRun(Protocol):
    def __call__(
        self, program: Program, files: list[Path], params: Params, ctx: RunContext
    ) -> dict[str, Any]: ...


class CalibratorRun(Protocol):
    def __call__(
        self, inputs: dict[str, Any], params: Params, ctx: RunContext
    ) -> dict[str, Any]: ...


class InspectRun(Protocol):
    def __call__(self, job: InspectionJob, params: Params, ctx: RunContext) -> Inspection: ...


#: kind → (its Protocol, the names of the positional arguments the orchestrator passes).
SIGNATURES: dict[str, tuple[type, tuple[str, ...]]] = {
    "loader": (LoaderRun, ("path", "params", "ctx")),
    "filter": (FilterRun, ("cloud", "params", "ctx")),
    "extractor": (ExtractorRun, ("cloud", "params", "ctx")),
    "fitter": (FitterRun, ("seam", "params", "ctx")),
    "nominal": (NominalRun, ("curves", "params", "ctx")),
    "frames": (FramesRun, ("curves", "params", "ctx")),
    "process": (ProcessRun, ("paths", "params", "ctx")),
    "post": (PostRun, ("paths", "params", "ctx")),
    "check": (CheckRun, ("paths", "programs", "params", "ctx")),
    "report": (ReportRun, ("state", "params", "ctx")),
    "uploader": (UploaderRun, ("program", "files", "params", "ctx")),
    "calibrator": (CalibratorRun, ("inputs", "params", "ctx")),
    "inspect": (InspectRun, ("job", "params", "ctx")),
}


def call_form(kind: str) -> str:
    """How the orchestrator calls a plugin of ``kind``, e.g. ``run(cloud, params, ctx)``."""
    return f"run({', '.join(SIGNATURES[kind][1])})"


def signature_problem(plugin: Plugin) -> str | None:
    """Why ``plugin`` cannot be called as its kind is called, or None when it can."""
    from gluekit.plugin import Params

    if not (isinstance(plugin.params, type) and issubclass(plugin.params, Params)):
        return f"params must be a gluekit Params subclass, got {plugin.params!r}"
    if not callable(plugin.run):
        return f"run is not callable: {plugin.run!r}"
    if plugin.kind not in SIGNATURES:  # a kind without a declared call form (test: none)
        return None
    names = SIGNATURES[plugin.kind][1]
    try:
        sig = inspect.signature(plugin.run)
    except (TypeError, ValueError):  # a builtin without a signature: nothing to check
        return None
    try:
        sig.bind(*names)
    except TypeError as err:
        return (
            f"run{sig} cannot be called as a {plugin.kind} plugin is called, "
            f"{call_form(plugin.kind)}: {err}"
        )
    return None
