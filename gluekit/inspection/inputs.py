"""The inputs of an inspection: the plan (result.json), its curves and planned beads, the
recipe and cell, the scans and their units. Bad usage raises ``InputError`` /
``RecipeError`` naming the file; see ``gluekit.inspection``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml
from pydantic import ValidationError

from gluekit.errors import InputError, Problem, RecipeError
from gluekit.files import sha256_file
from gluekit.geometry.grid import column_max, column_min
from gluekit.pipeline import METRE_SUSPECT_EXTENT_MM, _loader_for
from gluekit.plugin import Message, RunContext
from gluekit.recipe import Cell, Recipe, StageSpec, load_cell, load_recipe
from gluekit.registry import Registry
from gluekit.result import ScanResult
from gluekit.types import Cloud, Curve, FitStats


@dataclass
class Inputs:
    """What the inspection reads, resolved and validated (bad usage raises before)."""

    after: Path
    plan_path: Path
    plan: ScanResult
    plan_sha: str
    recipe: Recipe
    spec: StageSpec
    cell: Cell | None
    before: Path | None
    before_given: bool
    out_dir: Path = Path()
    messages: list[Message] = field(default_factory=list)


def read_plan(path: Path) -> tuple[ScanResult, str]:
    """The plan's result.json as the model and its sha256; InputError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such plan (expected a scan's result.json)")
    try:
        plan = ScanResult.model_validate_json(path.read_bytes())
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(top)"
        raise InputError(
            f"{path}: not a gluekit result.json (schema gluekit.result/1): {where}: {first['msg']}"
        ) from err
    return plan, sha256_file(path)


def resolve(
    after: Path,
    plan_path: Path,
    out_root: Path | None,
    recipe: Path | None,
    cell: Path | None,
    before: Path | None,
    overrides: list[str],
    registry: Registry,
) -> Inputs:
    """Read the plan, recipe and cell; find the before-scan (see the module docstring)."""
    after = Path(after)
    if not after.exists():
        raise InputError(f"{after}: no such after-scan")
    plan, sha = read_plan(plan_path)
    recipe_path = Path(recipe) if recipe else Path(plan.recipe.path)
    if not recipe_path.is_file():
        raise InputError(
            f"{plan_path}: the plan's recipe {recipe_path} is not found; give --recipe"
        )
    plan_overrides = [] if recipe else list(plan.recipe.overrides)
    rest = [o for o in overrides if not is_inspect_override(o)]
    rec = load_recipe(recipe_path, [*plan_overrides, *rest], registry)
    spec = inspect_stage(rec, registry, [o for o in overrides if is_inspect_override(o)])
    cell_path = Path(cell) if cell else (Path(plan.cell.path) if plan.cell else None)
    if cell_path is not None and not cell_path.is_file():
        raise InputError(f"{plan_path}: the plan's cell {cell_path} is not found; give --cell")
    cel = load_cell(cell_path, registry) if cell_path else None
    ins = Inputs(after, Path(plan_path), plan, sha, rec, spec, cel, None, before is not None)
    ins.out_dir = output_dir(Path(plan_path), out_root, plan.scan_id)
    if before is not None:
        if not Path(before).exists():
            raise InputError(f"{before}: no such before-scan")
        ins.before = Path(before)
    else:
        ins.before = _plan_scan(plan, Path(plan_path), ins.messages)
    return ins


def output_dir(plan_path: Path, out_root: Path | None, scan_id: str) -> Path:
    """Where the inspection of a plan goes: ``OUT/<id>/`` for a plan at
    ``OUT/<id>/result.json``, ``OUT/<id>/<cell>/`` for one at ``OUT/<id>/<cell>/result.json``
    (a scan planned for several cells). ``out_root`` (``-o``) replaces the plan's OUT."""
    plan_dir = Path(plan_path).resolve().parent
    cell = plan_dir.name if plan_dir.name != scan_id and plan_dir.parent.name == scan_id else ""
    root = Path(out_root) if out_root else (plan_dir.parent.parent if cell else plan_dir.parent)
    return root / scan_id / cell if cell else root / scan_id


def _plan_scan(plan: ScanResult, plan_path: Path, notes: list[Message]) -> Path | None:
    """The plan's own scan where it still is (as given, or next to the plan's folder)."""
    given = Path(plan.scan.path)
    for candidate in (given, plan_path.resolve().parent / given.name):
        if candidate.exists():
            return candidate
    notes.append(
        Message(
            "warning",
            "inspect",
            f"the plan's scan {given} is not found: inspecting against the plan's fitted faces",
        )
    )
    return None


def plan_curves(plan: ScanResult) -> list[Curve]:
    """The plan's fitted seams, rebuilt exactly from ``seams[].curve`` (scan frame)."""
    out = []
    for s in plan.seams:
        c = s.curve
        if c is None:
            continue
        out.append(
            Curve(
                seam_id=s.id,
                kind=s.kind,  # type: ignore[arg-type]
                degree=c.degree,
                knots=np.asarray(c.knots),
                control_points=np.asarray(c.control_points),
                normal_u=np.asarray(c.normal_u),
                skin_normals=np.asarray(c.skin_normals),
                wall_normals=np.asarray(c.wall_normals),
                fit=FitStats(float("nan"), float("nan")),
                frame=s.frame,
                stringer=s.stringer,
                side=s.side,
            )
        )
    return out


def planned(plan: ScanResult) -> tuple[dict[str, float], dict[str, float]]:
    """Per seam the process stage's section πr² (mm²) and volume (ml)."""
    area, volume = {}, {}
    for s in plan.seams:
        vol = s.process.volume_ml if s.process else None
        if vol is not None and s.length_mm > 0:
            volume[s.id] = float(vol)
            area[s.id] = 1000.0 * float(vol) / float(s.length_mm)
    return area, volume


def load_scan(path: Path, units: str, recipe: Recipe, registry: Registry, ctx: RunContext) -> Cloud:
    """A scan in mm, read by the recipe's loader or the one for its suffix."""
    spec = recipe.load
    if spec is None:
        name = _loader_for(path, registry)
        spec = StageSpec("loader", name, registry.get("loader", name).params(), key="load")
    cloud = registry.get("loader", spec.plugin).run(path, spec.params, ctx)
    if units == "m":
        cloud = Cloud(cloud.points * 1000.0, frame=cloud.frame)
    return Cloud(cloud.points, frame="scan")


def check_units(after: Cloud, curves: list[Curve], path: Path, units: str) -> None:
    """InputError when the after-scan's size says its unit is not the one declared."""
    pts = after.points
    extent = float(np.linalg.norm(column_max(pts) - column_min(pts))) if len(after) else 0.0
    corners = np.concatenate([c.control_points for c in curves])
    seams = float(np.linalg.norm(np.ptp(corners, axis=0)))
    if units == "mm" and extent < METRE_SUSPECT_EXTENT_MM <= seams:
        raise InputError(
            f"{path}: spans only {extent:.3g} mm but the recipe says units: mm and the plan's "
            f"seams span {seams:.0f} mm; it looks like metres: set `units: m` or convert it"
        )
    if extent > 200.0 * max(seams, 1.0):
        raise InputError(
            f"{path}: spans {extent:.0f} mm, the plan's seams {seams:.0f} mm; is it in "
            f"millimetres while the recipe says units: {units}?"
        )


def inspect_stage(recipe: Recipe, registry: Registry, overrides: list[str]) -> StageSpec:
    """The recipe's inspect stage (else the only inspect plugin installed, with its
    defaults), with the ``inspect.<param>=<value>`` overrides applied and validated."""
    spec = recipe.inspect
    if spec is None:
        names = [n for _, n in registry.names("inspect")]
        if len(names) != 1:
            raise InputError(
                f"{recipe.path}: no `inspect:` stage; name one of the inspect plugins: "
                f"{', '.join(names) or 'none installed'}"
            )
        spec = StageSpec("inspect", names[0], registry.get("inspect", names[0]).params(), "inspect")
    if not overrides:
        return spec
    model = registry.get("inspect", spec.plugin).params
    values = spec.params.model_dump()
    for item in overrides:
        key, _, value = item.partition("=")
        values[key.strip().removeprefix("inspect.")] = yaml.safe_load(value)
    try:
        return StageSpec("inspect", spec.plugin, model.model_validate(values), "inspect")
    except ValidationError as err:
        raise RecipeError(
            [
                Problem("--set", 0, 0, f"inspect.{'.'.join(map(str, e['loc']))}", e["msg"])
                for e in err.errors()
            ]
        ) from err


def is_inspect_override(item: str) -> bool:
    """``inspect.<param>=<value>``: applied to the inspect stage, not to the recipe file."""
    return item.partition("=")[0].strip().startswith("inspect.")
