"""Types of the scan program: the cell's ``scanner:`` block and ``scanpath.json``.

Frames (all mm): *scanner* — the line scanner's own: origin at its optical origin
(where the laser fan starts), z the view axis towards the work, y along the stripe,
x = y × z (along the lane: a pass travels along +x or, the way back, −x).
*stripe* — the TCP of a scan program: the stripe's centre at stand-off, axes as
the scanner's, so ``scanner_from_stripe`` is a shift of ``stand_off_mm`` along z
and the program's ``flange_from_tcp = flange_from_scanner @ scanner_from_stripe``.
This is the gluekit tool convention (z the tool axis towards the work, x along
the path): the reach check and the posts treat the stripe centre exactly like a
nozzle tip.

``scanpath.json`` (schema ``gluekit.scanpath/1``, ``ScanPathFile``) is written by
``gluekit scanpath`` and read by ``gluekit simulate --scanpath`` (its replay); see
docs/scanpath.md.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from gluekit.geometry.transforms import check_rigid

SCANPATH_SCHEMA = "gluekit.scanpath/1"
Matrix4 = list[list[float]]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ScannerBlock(_Model):
    """The cell's line scanner (``scanner:`` in the cell) and how it is carried.

    ``flange_from_scanner`` is the mount: a 4×4 (mm) or a YAML file
    ``{gluekit: 1, kind: flange_from_scanner, flange_from_scanner: [[...]]}``
    relative to the cell's folder (the cell loader reads and checks it).
    ``post`` holds options of the cell's post that differ for the scan program,
    above all the scanner's tool number (``{utool: 2}`` FANUC, ``{tool: 2}`` KUKA,
    ``{tool_name: tScanner}`` ABB): without them the program would name the gun's tool.
    """

    stand_off_mm: float = Field(
        150.0, ge=30, le=1000, description="Scanner origin to the stripe centre (the TCP)."
    )
    stripe_width_mm: float = Field(
        100.0, gt=5, le=300, description="Stripe width at stand-off, across the travel."
    )
    depth_of_field_mm: float = Field(
        50.0, gt=1, le=500, description="Half depth of field: the scanner records ± this."
    )
    tilt_deg: tuple[float, ...] = Field(
        (-30.0, 30.0),
        min_length=1,
        max_length=8,
        description="One pass per tilt about the travel over every seam lane; + puts the "
        "scanner on the lane's left (skin normal × travel).",
    )
    speed_mm_s: float = Field(100.0, gt=0, le=2000, description="TCP speed while scanning.")
    overlap_mm: float = Field(
        10.0,
        ge=0,
        le=200,
        description="Skin kept inside the stripe beside every seam, and run beyond its ends.",
    )
    aim_height_mm: float = Field(
        10.0, ge=0, le=100, description="The stripe centre lies this far above the skin."
    )
    approach_mm: float = Field(
        100.0, ge=0, le=1000, description="Approach and retract: back along the view axis."
    )
    flange_from_scanner: Matrix4 | str = Field(
        description="The scanner's mount: a rigid 4x4 (mm) or a kind: flange_from_scanner file."
    )
    body_mm: tuple[tuple[float, float], tuple[float, float], tuple[float, float]] = Field(
        ((-50.0, 50.0), (-70.0, 70.0), (-130.0, 0.0)),
        description="The scanner's housing as a box in the scanner frame, [[x0, x1], [y0, y1], "
        "[z0, z1]] mm (z towards the work; the default: 100 x 140 x 130 mm behind the optical "
        "origin). The clearance check keeps it clear of the panel.",
    )
    keep_out_mm: float = Field(
        50.0,
        ge=0,
        le=1000,
        description="Height above the design skin the panel and its fixture fill over the "
        "design (tallest stringer, clamps): the scanner body stays clearance_mm above it.",
    )
    clearance_mm: float = Field(
        10.0, ge=0, le=500, description="Least gap kept between the scanner body and the panel."
    )
    post: dict[str, Any] = Field(
        default_factory=dict,
        description="Post options for the scan program (the scanner's tool number, e.g. "
        "{utool: 2}); merged over the cell's post.",
    )

    @field_validator("tilt_deg")
    @classmethod
    def _tilts(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        bad = [t for t in v if not -75.0 <= t <= 75.0]
        if bad:
            raise ValueError(f"tilts {bad} outside -75..75 degrees")
        return v

    @field_validator("body_mm")
    @classmethod
    def _box(cls, v: tuple[tuple[float, float], ...]) -> tuple[tuple[float, float], ...]:
        bad = [f"{'xyz'[i]}: {lo:g}..{hi:g}" for i, (lo, hi) in enumerate(v) if not lo < hi]
        if bad:
            raise ValueError(f"each axis needs min < max, got {', '.join(bad)}")
        if not all(np.isfinite([lo for lo, _ in v] + [hi for _, hi in v])):
            raise ValueError("every value must be a finite number (mm)")
        return v

    @field_validator("post")
    @classmethod
    def _same_post(cls, v: dict[str, Any]) -> dict[str, Any]:
        if "plugin" in v:
            raise ValueError("the scan program uses the cell's post: give its options, not plugin")
        return v

    @field_validator("flange_from_scanner")
    @classmethod
    def _mount(cls, v: Matrix4 | str) -> Matrix4 | str:
        if not isinstance(v, str):
            check_rigid(np.asarray(v, dtype=float), "flange_from_scanner", 1e-5)
        return v


def read_mount_file(path: Path) -> np.ndarray:
    """The rigid 4×4 of a ``kind: flange_from_scanner`` YAML file; ValueError says why not."""
    from gluekit.errors import RecipeError
    from gluekit.yamlpos import load_yaml_data

    key = "flange_from_scanner"
    try:
        data = load_yaml_data(Path(path))
    except RecipeError as err:
        raise ValueError(f"{path}: cannot read it: {err.problems[0].text}") from err
    if not isinstance(data, dict) or key not in data:
        raise ValueError(f"{path}: expected key {key!r} holding a rigid 4x4 matrix (mm)")
    if data.get("kind") not in (None, key):
        raise ValueError(f"{path}: it is a {data.get('kind')!r} file, not {key!r}")
    if data.get("valid") is False:
        raise ValueError(f"{path}: it is marked invalid (valid: false)")
    try:
        return check_rigid(np.asarray(data[key], dtype=float), key, 1e-5)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}: {err}") from err


class ScanPass(_Model):
    """One pass of the scanner over a lane of seams, at one tilt.

    ``roles``, ``s_mm`` and the poses are per pose, in program order; ``s_mm`` is
    the arc length of the TCP along the pass (approach and retract repeat the end
    values). Poses are ``robot_from_tcp`` (robot frame) and ``part_from_tcp``
    (the design's part frame), the TCP being the stripe centre.
    """

    id: str = Field(description="The pass's id, also its seam id in the program.")
    lane: int = Field(description="Index of the lane (group of seams one stripe covers).")
    seams: list[str] = Field(description="Design seam ids the pass scans.")
    tilt_deg: float = Field(description="Tilt about the travel (+: scanner on the lane's left).")
    direction: Literal[1, -1] = Field(description="+1 along the lane's reference direction.")
    speed_mm_s: float = Field(description="Programmed TCP speed while scanning.")
    length_mm: float = Field(description="Length of the scanning stretch (run-in/out included).")
    roles: list[str] = Field(description="approach, lead_in, bead, lead_out, retract per pose.")
    s_mm: list[float]
    robot_from_tcp: list[Matrix4] = Field(description="Poses in the robot frame, mm.")
    part_from_tcp: list[Matrix4] = Field(description="Poses in the part frame, mm.")
    cross_mm: list[list[float]] = Field(
        description="Per seam of the pass: [least, greatest] offset from the stripe centre "
        "across the travel (mm, on the skin)."
    )


class ReachVerdict(_Model):
    """What the checks with a solve step (the reach check) said of the written program."""

    passed: bool
    checks: list[str] = Field(description="The checks that ran (recipe order).")
    reasons: list[str] = Field(description="One sentence per failed stretch.")
    metrics: dict[str, float] = Field(default_factory=dict)
    clearance_checked: bool = Field(
        False,
        description="The reach check's own gun clearance: never (it needs a scan cloud); the "
        "scanner's clearance from the design is `ScanPathFile.clearance`.",
    )


class ClearanceVerdict(_Model):
    """The scanner body's clearance from the panel as designed (``gluekit.scanpath_clear``)."""

    passed: bool
    clearance_mm: float = Field(description="Least gap required (the cell's scanner block).")
    keep_out_mm: float = Field(description="Keep-out layer over the design, above its skin.")
    body_mm: list[list[float]] = Field(description="The housing box in the scanner frame.")
    min_mm: float = Field(description="Least clearance of any pose, mm.")
    per_pass_min_mm: dict[str, float] = Field(description="Least clearance per pass id, mm.")
    too_close: dict[str, list[int]] = Field(
        description="Pass id → indices (program order, 0-based) of its poses under clearance_mm."
    )
    reasons: list[str] = Field(description="One sentence per pass with poses too close.")


class ProgramEntry(_Model):
    """One program file as written under ``programs/``."""

    path: str
    name: str
    post: str
    lines: int
    sha256: str
    released: bool


class ScanPathFile(_Model):
    """``scanpath.json``: the scan program's passes, placement, reach verdict and files."""

    schema_: Literal["gluekit.scanpath/1"] = Field(SCANPATH_SCHEMA, alias="schema")
    status: Literal["released", "held"]
    reasons: list[str] = Field(description="Why the program is not released (empty: it is).")
    recipe: dict[str, str] = Field(description="path, name, sha256 of the recipe.")
    cell: dict[str, str] = Field(description="path, name, sha256 of the cell.")
    nominal_file: str = Field(description="The design seams file (part frame).")
    seams: list[str] = Field(description="Every design seam id; each is in some pass.")
    placement: Literal["recipe", "cell"] = Field(description="Where tracker_from_part came from.")
    tracker_from_part: Matrix4
    robot_from_tracker: Matrix4
    robot_from_part: Matrix4 = Field(description="robot_from_tracker @ tracker_from_part.")
    flange_from_tcp: Matrix4 = Field(description="flange_from_scanner @ scanner_from_stripe.")
    scanner: dict[str, Any] = Field(description="The cell's scanner block as used.")
    passes: list[ScanPass]
    reach: ReachVerdict
    clearance: ClearanceVerdict | None = Field(
        None, description="The scanner's clearance from the design (None: older files)."
    )
    programs: list[ProgramEntry]
    messages: list[str] = Field(default_factory=list, description="Warnings of the run.")

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @classmethod
    def read(cls, path: Path) -> ScanPathFile:
        """Read and validate a scanpath.json; ValueError with the file's name on bad content."""
        try:
            data = json.loads(Path(path).read_text(encoding="utf-8"))
            return cls.model_validate(data)
        except (OSError, ValueError) as err:
            first = str(err).splitlines()
            raise ValueError(f"{path}: not a valid scanpath.json: {' '.join(first[:3])}") from err

    def dump_json(self) -> str:
        """The file's text (schema key spelt ``schema``)."""
        return json.dumps(self.model_dump(mode="json", by_alias=True), indent=1) + "\n"


@dataclass(frozen=True)
class CellScanner:
    """A validated ``scanner:`` block: the block, its mount and the scan program's post.

    flange_from_scanner : (4, 4) rigid, mm, maps scanner coordinates to the flange.
    post : the cell's post (``gluekit.recipe.StageSpec``) with ``block.post`` merged
        over its options, validated by the post's own parameter model.
    """

    block: ScannerBlock
    flange_from_scanner: np.ndarray
    post: Any

    def flange_from_tcp(self) -> np.ndarray:
        """``flange_from_scanner @ scanner_from_stripe``: the scan program's TCP (mm)."""
        scanner_from_stripe = np.eye(4)
        scanner_from_stripe[2, 3] = self.block.stand_off_mm
        return self.flange_from_scanner @ scanner_from_stripe
