"""Recipes (one per panel type) and cells (one per robot cell): loading and validation.

Both are YAML with ``gluekit: 1``. Every problem is collected, then raised
together as one ``RecipeError`` with ``file:line:column``, the key path, what
was expected and what was found, and a "did you mean" for unknown names.
Paths inside a file resolve relative to that file. Validation finishes before
any scan is read.

Recipe keys and the stage kind each names::

    load: loader   filters: [filter]   extract: extractor   fit: fitter
    nominal: nominal   frames: frames   process: process   checks: [check]   reports: [report]

The list stages are named in the plural like ``filters:``; the old singular ``check:``
and ``report:`` are still read, with a deprecation note (``Recipe.deprecated``).
``nominal:`` (optional) compares the found seams with the panel's design seams;
its plugin defaults to ``layout`` (``nominal: {seams: design.csv}``), and its file
parameters resolve against the recipe's folder (see docs/nominal.md).

A stage is ``{plugin: NAME, <param>: <value>, ...}``. A cell names the robot,
the post-processor (``post:``), calibration files and the upload target;
see docs/architecture.md.
"""

from __future__ import annotations

import difflib
import hashlib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from gluekit.acceptance import SeamAcceptance
from gluekit.calibration import (
    PLACEMENT_KINDS,
    CalibrationLimits,
    judge,
    read_calibration_file,
    read_placement_file,
)
from gluekit.errors import InputError, PluginError, Problem, RecipeError, excerpt
from gluekit.files import sha256_file
from gluekit.geometry.transforms import check_rigid
from gluekit.layout import (
    STATION_OVERLAP_MM,
    StationSpec,
    check_stations,
    parse_stations,
    parse_track,
)
from gluekit.overrides import apply_overrides
from gluekit.plugin import Params, field_bounds, field_type_name
from gluekit.registry import Registry, get_registry
from gluekit.scanpath_model import CellScanner, ScannerBlock, read_mount_file
from gluekit.stages import DEFAULT_PLUGINS, LIST_STAGES, RENAMED_KEYS, SINGLE_STAGES
from gluekit.trust import Trust, is_under
from gluekit.types import TrackSpec
from gluekit.yamlpos import KeyPath, Marks, load_yaml_raw, read_limited

SCHEMA_VERSION = 1
RECIPE_KEYS = (
    "gluekit",
    "name",
    "description",
    "units",
    "plugin_paths",
    "acceptance",
    *SINGLE_STAGES,
    *LIST_STAGES,
)
CELL_KEYS = (
    "gluekit",
    "name",
    "description",
    "robot",
    "post",
    "calibration",
    "upload",
    "plugin_paths",
    "stations",
    "scanner",
)
ROBOT_KEYS = ("model", "urdf", "world_from_base", "track")
CALIBRATION_KEYS = ("robot_from_tracker", "flange_from_tcp")
#: Largest URDF a cell may name.
MAX_URDF_BYTES = 16 << 20


@dataclass(frozen=True)
class StageSpec:
    """One configured plugin: kind, plugin name and its validated parameters."""

    kind: str
    plugin: str
    params: Params
    key: str = ""


@dataclass(frozen=True)
class Recipe:
    """A validated recipe. Stages left out are None or empty and get skipped."""

    name: str
    path: Path
    sha256: str
    units: str = "mm"
    description: str = ""
    load: StageSpec | None = None
    filters: tuple[StageSpec, ...] = ()
    extract: StageSpec | None = None
    fit: StageSpec | None = None
    nominal: StageSpec | None = None
    frames: StageSpec | None = None
    process: StageSpec | None = None
    checks: tuple[StageSpec, ...] = ()
    reports: tuple[StageSpec, ...] = ()
    overrides: tuple[str, ...] = ()
    unchecked: tuple[str, ...] = ()
    deprecated: tuple[str, ...] = ()
    acceptance: SeamAcceptance = field(default_factory=SeamAcceptance)
    inspect: StageSpec | None = None


@dataclass(frozen=True)
class RobotSpec:
    """The cell's robot: a built-in model name or an URDF, and where its base stands.

    ``world_from_base`` is the base's pose at the track's zero when ``track`` is given.
    """

    model: str
    urdf: Path | None = None
    world_from_base: np.ndarray = field(default_factory=lambda: np.eye(4))
    track: TrackSpec | None = None


@dataclass(frozen=True)
class Cell:
    """A validated cell: robot, post-processor, calibration and upload target.

    ``calibration`` maps ``robot_from_tracker``/``flange_from_tcp`` to 4×4 (mm) arrays,
    plus ``meta`` (per file: path, sha256, rms_mm, residuals, date); every file in it is
    within ``calibration_limits``. It may also hold ``tracker_from_part``, the fixture's
    placement of the part in the tracker frame (a rigid ``kind: tracker_from_part``
    file, no residuals: meta path and sha256), which a recipe's ``nominal:`` uses when
    it says ``tracker_from_part: cell`` or leaves the key out (docs/nominal.md).
    ``calibration_none`` is the cell's ``calibration: none``: identity on purpose
    (scans already in the robot frame, TCP at the flange).
    ``stations``: the robot's base positions, each with its own ``robot_from_tracker``
    (``calibration["robot_from_tracker"]`` is then the first station's, the seam-naming
    datum; ``meta`` lists each station's file as ``robot_from_tracker[<name>]``);
    neighbouring stations' beads overlap by ``station_overlap_mm`` where a seam is split.
    """

    name: str
    path: Path
    sha256: str
    robot: RobotSpec
    post: StageSpec
    upload: StageSpec | None = None
    calibration: dict[str, Any] = field(default_factory=dict)
    calibration_none: bool = False
    calibration_limits: CalibrationLimits = field(default_factory=CalibrationLimits)
    stations: tuple[StationSpec, ...] = ()
    station_overlap_mm: float = STATION_OVERLAP_MM
    scanner: CellScanner | None = None

    def missing_calibration(self) -> list[str]:
        """Calibration kinds the cell needs but does not give (empty with ``calibration: none``)."""
        if self.calibration_none:
            return []
        return [k for k in CALIBRATION_KEYS if k not in self.calibration]

    unchecked: tuple[str, ...] = ()


def suggest(name: str, choices: list[str]) -> str:
    """A " (did you mean `x`?)" suffix when a close match exists."""
    close = difflib.get_close_matches(str(name), choices, n=1, cutoff=0.6)
    return f" (did you mean `{close[0]}`?)" if close else ""


class _Checker:
    """Collects problems for one file while building its specs."""

    def __init__(
        self,
        marks: Marks,
        registry: Registry,
        trust: Trust | None = None,
        base_dir: Path | None = None,
    ) -> None:
        self.marks = marks
        self.registry = registry
        self.base_dir = base_dir
        self.trust = trust or Trust()
        self.problems: list[Problem] = []
        self.unloaded = False  # plugin folders named but not imported (check without plugins)
        self.unchecked: list[str] = []

    def add(self, path: KeyPath, text: str) -> None:
        self.problems.append(self.marks.problem(path, text))

    def keys(self, data: dict[str, Any], allowed: tuple[str, ...], path: KeyPath) -> None:
        for key in data:
            if key not in allowed:
                self.add(
                    (*path, key),
                    f"unknown key {excerpt(key)!r}{suggest(str(key), list(allowed))}; "
                    f"expected one of: {', '.join(allowed)}",
                )

    def header(self, data: Any) -> bool:
        if not isinstance(data, dict):
            self.add((), f"expected a mapping at the top level, got {type(data).__name__}")
            return False
        if "gluekit" not in data:
            self.add((), "missing key 'gluekit' (the schema version); expected `gluekit: 1`")
        elif data["gluekit"] != SCHEMA_VERSION:
            got = excerpt(repr(data["gluekit"]))
            self.add(("gluekit",), f"unsupported schema version {got}; expected 1")
        return True

    def stage(self, raw: Any, kind: str, path: KeyPath) -> StageSpec | None:
        if isinstance(raw, str):
            raw = {"plugin": raw}
        if not isinstance(raw, dict):
            self.add(
                path, f"expected a mapping like {{plugin: NAME, ...}}, got {excerpt(repr(raw))}"
            )
            return None
        name = raw.get("plugin")
        if not isinstance(name, str):
            self.add(path, f"missing key 'plugin' (the name of a {kind} plugin)")
            return None
        if not self.registry.has(kind, name) and self.unloaded:
            self.unchecked.append(f"{'.'.join(map(str, path))}: {kind} plugin {excerpt(name)!r}")
            return None
        if not self.registry.has(kind, name):
            names = [n for _, n in self.registry.names(kind)]
            self.add(
                (*path, "plugin"),
                f"unknown {kind} plugin {excerpt(name)!r}{suggest(name, names)}; "
                f"known: {', '.join(names) or 'none'}",
            )
            return None
        try:
            plugin = self.registry.get(kind, name)
        except PluginError as err:
            self.add((*path, "plugin"), str(err))
            return None
        values = {k: v for k, v in raw.items() if k != "plugin"}
        try:
            # the file's folder: parameters naming files resolve against it
            params = plugin.params.model_validate(values, context={"base_dir": self.base_dir})
        except ValidationError as err:
            self._param_errors(err, plugin.params, path)
            return None
        return StageSpec(kind, name, params, key=".".join(str(p) for p in path))

    def _param_errors(self, err: ValidationError, model: type[BaseModel], path: KeyPath) -> None:
        fields = list(model.model_fields)
        for e in err.errors():
            loc = tuple(e["loc"])
            where = (*path, *loc)
            if e["type"] == "extra_forbidden":
                self.add(
                    where,
                    f"unknown parameter {loc[-1]!r}{suggest(str(loc[-1]), fields)}; "
                    f"expected one of: {', '.join(fields) or '(none)'}",
                )
                continue
            info = model.model_fields.get(str(loc[0])) if loc else None
            expected = _describe_field(info) if info is not None else ""
            msg, given = e["msg"], e.get("input")
            if e["type"] == "value_error" and isinstance(given, str) and given and given in msg:
                # a validator that read the named file says what is wrong, where in it
                self.add(where, msg.removeprefix("Value error, "))
                continue
            self.add(where, f"{msg}; got {excerpt(repr(given))}{expected}")


def _describe_field(info: Any) -> str:
    """ " (expected float ≥ 0.01: radius of ...)" from a pydantic FieldInfo."""
    ann = field_type_name(info)
    bounds = [f"{sym} {val}" for sym, val in field_bounds(info)]
    text = f" (expected {ann}{' ' + ', '.join(bounds) if bounds else ''}"
    return text + (f": {info.description}" if info.description else "") + ")"


def _plugin_paths(data: dict[str, Any], base: Path, chk: _Checker) -> None:
    """Register (or, without ``trust.load``, only check) the file's plugin folders."""
    raw = data.get("plugin_paths") or []
    if not isinstance(raw, list):
        chk.add(("plugin_paths",), f"expected a list of folders, got {excerpt(repr(raw))}")
        return
    if raw and chk.trust.refuse:
        chk.add(("plugin_paths",), f"not allowed here: {chk.trust.refuse}")
        return
    for i, folder in enumerate(raw):
        path = (base / str(folder)).resolve()
        root = chk.trust.not_under
        if root is not None and is_under(path, root):
            chk.add(
                ("plugin_paths", i),
                f"plugin folder {str(path)!r} is inside the scan folder {str(root)!r}: "
                "code from the scan folder is never run",
            )
        elif not chk.trust.load:
            chk.unloaded = True
            if not path.is_dir():
                chk.add(("plugin_paths", i), f"plugin folder {path} does not exist")
        else:
            try:
                chk.registry.add_folder(path, not_under=root)
            except PluginError as err:
                chk.add(("plugin_paths", i), str(err))


def _stages(data: dict[str, Any], chk: _Checker) -> dict[str, Any]:
    stages: dict[str, Any] = {}
    for key, kind in SINGLE_STAGES.items():
        raw = data.get(key)
        if isinstance(raw, dict) and "plugin" not in raw and key in DEFAULT_PLUGINS:
            raw = {"plugin": DEFAULT_PLUGINS[key], **raw}
        if raw is not None:
            stages[key] = chk.stage(raw, kind, (key,))
    for key, kind in LIST_STAGES.items():
        raw = data.get(key) or []
        raw = [raw] if isinstance(raw, dict | str) else raw
        if not isinstance(raw, list):
            chk.add((key,), f"expected a list of stages, got {excerpt(repr(raw))}")
            continue
        stages[key] = tuple(s for i, r in enumerate(raw) if (s := chk.stage(r, kind, (key, i))))
    return stages


def _renamed_keys(data: dict[str, Any], marks: Marks, chk: _Checker) -> list[str]:
    """Read old keys (``RENAMED_KEYS``) as their new names; the notes saying so."""
    notes = []
    for old, new in RENAMED_KEYS.items():
        if old not in data:
            continue
        line, col = marks.at((old,))
        if new in data:
            chk.add((old,), f"both {old!r} (the old name) and {new!r}: keep only {new!r}")
            del data[old]  # said once, not again as an unknown key
            continue
        data[new] = data.pop(old)
        marks.rename(old, new)
        notes.append(f"{marks.file}:{line}:{col}: key {old!r} is deprecated; write {new!r}")
    return notes


def load_recipe(
    path: Path,
    overrides: list[str] | None = None,
    registry: Registry | None = None,
    trust: Trust | None = None,
) -> Recipe:
    """Read and validate a recipe; RecipeError lists every problem.

    trust : what its ``plugin_paths:`` may do (``gluekit.trust``); default: import them.
    """
    path = Path(path)
    data, marks, raw = load_yaml_raw(path)
    chk = _Checker(marks, registry or get_registry(), trust, base_dir=path.resolve().parent)
    if not chk.header(data):
        raise RecipeError(chk.problems)
    deprecated = _renamed_keys(data, marks, chk)
    chk.problems += apply_overrides(data, list(overrides or []))
    chk.keys(data, RECIPE_KEYS, ())
    _plugin_paths(data, path.parent, chk)
    units = data.get("units", "mm")
    if units not in ("mm", "m"):
        got = excerpt(repr(units))
        chk.add(("units",), f"expected 'mm' or 'm' (the scan's length unit), got {got}")
    stages = _stages(data, chk)
    acceptance = _acceptance(data.get("acceptance"), chk)
    if chk.problems:
        raise RecipeError(chk.problems)
    digest = hashlib.sha256(raw + "\n".join(overrides or []).encode()).hexdigest()
    return Recipe(
        name=str(data.get("name") or path.stem),
        path=path.resolve(),
        sha256=digest,
        units=units,
        description=str(data.get("description", "")),
        overrides=tuple(overrides or []),
        unchecked=tuple(chk.unchecked),
        acceptance=acceptance,
        deprecated=tuple(deprecated),
        **stages,
    )


def _acceptance(raw: Any, chk: _Checker) -> SeamAcceptance:
    """The recipe's per-seam tolerances (``gluekit.acceptance``); defaults where not given."""
    if raw is None:
        return SeamAcceptance()
    try:
        return SeamAcceptance.model_validate(raw)
    except ValidationError as err:
        chk._param_errors(err, SeamAcceptance, ("acceptance",))
        return SeamAcceptance()


def _calibration_file(
    path: Path, key: str, limits: CalibrationLimits, chk: _Checker, where: KeyPath
) -> tuple[np.ndarray, dict[str, Any]] | None:
    """The rigid 4×4 under ``key`` in a calibration file and its metadata, if within limits."""
    if not path.is_file():
        chk.add(where, f"calibration file {str(path)!r} not found")
        return None
    try:
        cal = read_calibration_file(path, key, sha256_file(path))
    except (OSError, ValueError) as err:
        chk.add(where, f"calibration file {str(path)!r}: {err}")
        return None
    for why in judge(cal, limits):
        chk.add(where, f"calibration file {str(path)!r}: {why}")
    return cal.matrix, cal.meta()


def _calibration(
    raw: Any, base: Path, chk: _Checker
) -> tuple[dict[str, Any], bool, CalibrationLimits]:
    """The cell's calibration: (key → 4×4 plus ``meta``, declared ``none``, limits)."""
    limits = CalibrationLimits()
    if raw == "none":
        return {}, True, limits
    if raw is None:
        return {}, False, limits
    if not isinstance(raw, dict):
        chk.add(
            ("calibration",),
            f"expected a mapping of calibration files, or `none` (no calibration on "
            f"purpose), got {excerpt(repr(raw))}",
        )
        return {}, False, limits
    chk.keys(raw, (*CALIBRATION_KEYS, *PLACEMENT_KINDS, "limits"), ("calibration",))
    if raw.get("limits") is not None:
        try:
            limits = CalibrationLimits.model_validate(raw["limits"])
        except ValidationError as err:
            chk._param_errors(err, CalibrationLimits, ("calibration", "limits"))
    calib: dict[str, Any] = {}
    for key in CALIBRATION_KEYS:
        if raw.get(key):
            file = (base / str(raw[key])).resolve()
            found = _calibration_file(file, key, limits, chk, ("calibration", key))
            if found is not None:
                calib[key] = found[0]
                calib.setdefault("meta", {})[key] = found[1]
    for key in PLACEMENT_KINDS:
        if raw.get(key):
            file = (base / str(raw[key])).resolve()
            placed = _placement_file(file, key, chk, ("calibration", key))
            if placed is not None:
                calib[key] = placed[0]
                calib.setdefault("meta", {})[key] = placed[1]
    return calib, False, limits


def _placement_file(
    path: Path, key: str, chk: _Checker, where: KeyPath
) -> tuple[np.ndarray, dict[str, Any]] | None:
    """The rigid 4×4 of a fixture placement file (``tracker_from_part``) and its metadata.

    Not a ``gluekit calibrate`` file: measured on the fixture, it has no residuals for
    the cell's limits to judge; it must be rigid (``read_placement_file``).
    """
    if not path.is_file():
        chk.add(where, f"placement file {str(path)!r} not found")
        return None
    try:
        sha = sha256_file(path)
        matrix = read_placement_file(path, key)
    except (OSError, InputError) as err:
        chk.add(where, f"placement file {str(path)!r} cannot be read: {err}")
        return None
    except ValueError as err:
        chk.add(where, f"placement file: {err}")
        return None
    return matrix, {"path": str(path), "sha256": sha}


def _check_urdf(urdf: Path, chk: _Checker) -> None:
    """A problem unless ``urdf`` is a readable URDF (XML with a ``<robot>`` root)."""
    where = ("robot", "urdf")
    try:
        raw = read_limited(urdf, MAX_URDF_BYTES)
    except RecipeError as err:
        text = err.problems[0].text
        chk.add(where, f"URDF file {str(urdf)!r}: {'not found' if 'No such' in text else text}")
        return
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as err:
        chk.add(where, f"URDF file {str(urdf)!r} is not XML: {err}")
        return
    if root.tag != "robot" or root.find("link") is None:
        chk.add(where, f"URDF file {str(urdf)!r}: expected a <robot> element with links")


def _known_model(model: str, chk: _Checker) -> None:
    """A problem unless a check plugin's ``robot_models()`` lists ``model`` (see registry)."""
    models = chk.registry.robot_models()
    norm = {_norm_model(m): m for m in models}
    if _norm_model(model) in norm:
        return
    if chk.unloaded:
        chk.unchecked.append(f"robot.model {excerpt(model)!r}")
        return
    known = ", ".join(sorted(models)) or "none (no check plugin lists robot models)"
    chk.add(
        ("robot", "model"),
        f"unknown robot model {excerpt(model)!r}{suggest(model, list(models))}; known: "
        f"{known}; or give `urdf:` with the robot's URDF",
    )


def _norm_model(name: str) -> str:
    return str(name).strip().lower().replace("-", "_").replace("/", "_").replace(" ", "_")


def _robot(raw: Any, base: Path, chk: _Checker) -> RobotSpec | None:
    if not isinstance(raw, dict) or not (raw.get("model") or raw.get("urdf")):
        chk.add(
            ("robot",),
            "expected a mapping with 'model' (built-in robot model name) and/or 'urdf' (path)",
        )
        return None
    chk.keys(raw, ROBOT_KEYS, ("robot",))
    urdf = (base / str(raw["urdf"])).resolve() if raw.get("urdf") else None
    if urdf is not None:
        _check_urdf(urdf, chk)
    else:
        _known_model(str(raw["model"]), chk)
    wfb = np.eye(4)
    if raw.get("world_from_base") is not None:
        try:
            wfb = check_rigid(raw["world_from_base"], "world_from_base")
        except (ValueError, TypeError) as err:
            chk.add(("robot", "world_from_base"), excerpt(str(err), 200))
    model = str(raw.get("model") or (urdf.stem if urdf is not None else ""))
    track = parse_track(raw.get("track"), chk)
    return RobotSpec(model=model, urdf=urdf, world_from_base=wfb, track=track)


def load_cell(path: Path, registry: Registry | None = None, trust: Trust | None = None) -> Cell:
    """Read and validate a cell file and the calibration files it names.

    The robot must be a model some check plugin lists (``robot_models``) or an
    URDF; ``trust`` as for ``load_recipe``.
    """
    path = Path(path)
    data, marks, raw = load_yaml_raw(path)
    chk = _Checker(marks, registry or get_registry(), trust, base_dir=path.resolve().parent)
    if not chk.header(data):
        raise RecipeError(chk.problems)
    chk.keys(data, CELL_KEYS, ())
    _plugin_paths(data, path.parent, chk)
    robot = _robot(data.get("robot"), path.parent, chk)
    post = None
    if data.get("post") is None:
        chk.add((), "missing key 'post' (the post-processor, e.g. `post: {plugin: fanuc_ls}`)")
    else:
        post = chk.stage(data["post"], "post", ("post",))
    upload = chk.stage(data["upload"], "uploader", ("upload",)) if data.get("upload") else None
    calib, calib_none, limits = _calibration(data.get("calibration"), path.parent, chk)
    stations, overlap, station_meta = parse_stations(
        data.get("stations"), path.parent, limits, chk, _calibration_file
    )
    check_stations(data, robot, calib_none, chk)
    if stations:
        calib["robot_from_tracker"] = stations[0].robot_from_tracker
        calib.setdefault("meta", {}).update(station_meta)
    scanner = _scanner(data, path.parent, chk) if data.get("scanner") is not None else None
    if chk.problems or robot is None or (post is None and not chk.unchecked):
        raise RecipeError(chk.problems)
    return Cell(
        name=str(data.get("name") or path.stem),
        path=path.resolve(),
        sha256=hashlib.sha256(raw).hexdigest(),
        robot=robot,
        post=post,  # type: ignore[arg-type]  # None only when unchecked (gluekit check)
        upload=upload,
        calibration=calib,
        calibration_none=calib_none,
        calibration_limits=limits,
        stations=stations,
        station_overlap_mm=overlap,
        scanner=scanner,
        unchecked=tuple(chk.unchecked),
    )


def _scanner(data: dict[str, Any], base: Path, chk: _Checker) -> CellScanner | None:
    """The cell's ``scanner:`` block (``gluekit.scanpath_model``): mount read, post merged."""
    where: KeyPath = ("scanner",)
    raw = data["scanner"]
    if not isinstance(raw, dict):
        chk.add(
            where, f"expected a mapping (stand_off_mm, tilt_deg, ...), got {excerpt(repr(raw))}"
        )
        return None
    try:
        block = ScannerBlock.model_validate(raw)
    except ValidationError as err:
        chk._param_errors(err, ScannerBlock, where)
        return None
    mount = block.flange_from_scanner
    try:
        matrix = (
            read_mount_file((base / mount).resolve())
            if isinstance(mount, str)
            else np.asarray(mount, dtype=float)
        )
    except ValueError as err:
        chk.add((*where, "flange_from_scanner"), excerpt(str(err), 300))
        return None
    cell_post = data.get("post")
    cell_post = {"plugin": cell_post} if isinstance(cell_post, str) else cell_post
    post = None
    if isinstance(cell_post, dict):
        post = chk.stage({**cell_post, **block.post}, "post", (*where, "post"))
    return CellScanner(block, matrix, post)
