"""Calibration files and their quality limits: one place that reads and judges them.

A calibration file (written by ``gluekit calibrate``, see docs/architecture.md) holds
one rigid 4×4 (mm) under its ``kind`` — ``flange_from_tcp`` (4-point TCP) or
``robot_from_tracker`` (nozzle scans + SVD) — with the residual of every input pose
(``residuals_mm``), their RMS (``rms_mm``) and the date it was made. A *placement*
file (``tracker_from_part``: where the fixture holds the part, measured with tooling
balls) holds only its rigid 4×4 (``read_placement_file``).

Why limits here and not only in ``gluekit calibrate``: a file can be edited, copied
from another cell or made by an older version; the cell loader judges every file it
is given by the file's own numbers against the cell's limits, so a calibration that
``calibrate`` would refuse can never slip into a run. The defaults come from the
seed's accuracy budget: seams are located to tens of µm and the bead tolerates
about 2 mm, so 0.1 mm RMS per calibration leaves the bead's budget to the path.
"""

from __future__ import annotations

import datetime as dt
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gluekit.errors import RecipeError
from gluekit.geometry.transforms import check_rigid
from gluekit.yamlpos import load_yaml, load_yaml_data

KINDS = ("flange_from_tcp", "robot_from_tracker")
#: Placement files: a rigid 4×4 measured on the fixture (tooling balls), not solved by
#: ``gluekit calibrate``: no residuals to judge, only rigidity (``read_placement_file``).
PLACEMENT_KINDS = ("tracker_from_part",)
#: A placement's rotation must be orthonormal within this (then it is re-orthonormalised).
PLACEMENT_RIGID_TOL = 1e-5


class CalibrationLimits(BaseModel):
    """A cell's limits on its calibration files (``calibration.limits`` in the cell)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    tcp_max_rms_mm: float = Field(
        0.1, gt=0, le=10, description="Largest RMS of the TCP's touch-pose residuals."
    )
    tcp_max_residual_mm: float = Field(
        0.25, gt=0, le=10, description="Largest residual of any one touch pose."
    )
    tracker_max_rms_mm: float = Field(
        0.1, gt=0, le=10, description="Largest RMS of the tracker→robot residuals."
    )
    tracker_max_residual_mm: float = Field(
        0.25, gt=0, le=10, description="Largest residual of any one nozzle scan."
    )
    max_age_days: float | None = Field(
        None, gt=0, le=3650, description="Oldest calibration accepted (None: any age)."
    )

    def for_kind(self, kind: str) -> tuple[float, float]:
        """(max RMS, max per-pose residual) in mm for ``kind``."""
        if kind == "flange_from_tcp":
            return self.tcp_max_rms_mm, self.tcp_max_residual_mm
        return self.tracker_max_rms_mm, self.tracker_max_residual_mm


@dataclass(frozen=True)
class CalibrationFile:
    """One calibration file as read: the 4×4 (mm) and what the file says of itself."""

    kind: str
    path: Path
    matrix: np.ndarray
    rms_mm: float
    residuals_mm: tuple[float, ...]
    date: dt.datetime | None
    sha256: str

    def meta(self) -> dict[str, Any]:
        """What result.json's ``calibration`` section records of the file."""
        return {
            "path": str(self.path),
            "sha256": self.sha256,
            "rms_mm": self.rms_mm,
            "max_residual_mm": max(self.residuals_mm, default=0.0),
            "residuals_mm": list(self.residuals_mm),
            "date": self.date.strftime("%Y-%m-%dT%H:%M:%SZ") if self.date else None,
        }


def _date(value: Any) -> dt.datetime | None:
    if isinstance(value, dt.datetime):
        return value if value.tzinfo else value.replace(tzinfo=dt.UTC)
    if isinstance(value, str):
        try:
            parsed = dt.datetime.fromisoformat(value.replace("Z", "+00:00"))
        except ValueError:
            return None
        return parsed if parsed.tzinfo else parsed.replace(tzinfo=dt.UTC)
    return None


def read_calibration_file(path: Path, kind: str, sha256: str = "") -> CalibrationFile:
    """Read a calibration file of ``kind``; ``ValueError`` says what is wrong with it."""
    path = Path(path)
    try:
        data = load_yaml_data(path)
    except RecipeError as err:
        raise ValueError(
            f"cannot read it: {err.problems[0].text if err.problems else err}"
        ) from err
    if not isinstance(data, dict) or kind not in data:
        raise ValueError(f"expected key {kind!r} holding a rigid 4x4 matrix (mm)")
    if data.get("kind") not in (None, kind):
        raise ValueError(f"it is a {data.get('kind')!r} calibration, not {kind!r}")
    if data.get("valid") is False:
        raise ValueError("it is marked invalid (valid: false): recalibrate")
    try:
        matrix = check_rigid(np.asarray(data[kind], dtype=float), kind)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{kind}: {err}") from err
    rms = data.get("rms_mm")
    residuals = data.get("residuals_mm")
    if not isinstance(rms, int | float) or not np.isfinite(rms):
        raise ValueError("no rms_mm: not a file written by `gluekit calibrate` (recalibrate)")
    if not isinstance(residuals, list) or not residuals:
        raise ValueError("no residuals_mm: not a file written by `gluekit calibrate`")
    try:
        res = tuple(float(r) for r in residuals)
    except (TypeError, ValueError) as err:
        raise ValueError(f"residuals_mm: expected numbers ({err})") from err
    return CalibrationFile(kind, path, matrix, float(rms), res, _date(data.get("date")), sha256)


def read_placement_file(path: Path, key: str = "tracker_from_part") -> np.ndarray:
    """A fixture placement file's rigid 4×4 (mm); ``ValueError('FILE:LINE: why')`` if bad.

    ``{gluekit: 1, kind: KEY, KEY: [[...4 rows...]]}`` (``tracker_from_part``: part
    frame → tracker frame). Other keys (``rms_mm``, ``date``, ``inputs``, ...) are the
    file's author's and ignored; ``valid: false`` is refused. The rotation must be
    orthonormal within ``PLACEMENT_RIGID_TOL``; it is returned re-orthonormalised.
    Read with the bounded YAML loader (size, depth and alias limits).
    """
    path = Path(path)
    try:
        data, marks = load_yaml(path)
    except RecipeError as err:
        first = err.problems[0] if err.problems else None
        if first is None or not first.line:
            text = first.text if first is not None else str(err)
            raise ValueError(f"{path}: cannot read the {key} file: {text}") from None
        raise ValueError(f"{path}:{first.line}: {first.text}") from None

    def line_of(name: str) -> int:
        return marks.at((name,))[0]

    if not isinstance(data, dict) or key not in data:
        raise ValueError(f"{path}:1: expected key {key!r} holding a rigid 4x4 matrix (mm)")
    if data.get("kind", key) != key:
        raise ValueError(f"{path}:{line_of('kind')}: kind is {data['kind']!r}, expected {key!r}")
    if data.get("valid") is False:
        raise ValueError(f"{path}:{line_of('valid')}: marked invalid (valid: false)")
    try:
        mat = np.asarray(data[key], dtype=float)
        if not np.all(np.isfinite(mat)):
            raise ValueError(f"{key}: every value must be a finite number")
        mat = check_rigid(mat, key, tol=PLACEMENT_RIGID_TOL)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{path}:{line_of(key)}: {err}") from None
    u, _, vt = np.linalg.svd(mat[:3, :3])
    out = mat.copy()
    out[:3, :3] = u @ vt
    return out


#: Where a recipe's ``nominal:`` placement comes from (``fixture_placement``).
PLACEMENT_SOURCES = ("recipe", "cell", "auto")


def fixture_placement(
    choice: str | None, recipe_file: np.ndarray | None, cell: np.ndarray | None
) -> tuple[np.ndarray | None, str, str]:
    """Which ``tracker_from_part`` a recipe's ``nominal:`` uses: (4×4 or None, source, why).

    ``choice`` is the recipe's ``nominal.tracker_from_part`` (None: left out),
    ``recipe_file`` the matrix of the file it names, ``cell`` the cell's
    ``calibration.tracker_from_part``. Precedence:

    1. a file in the recipe → it (``recipe``); the cell's is not used;
    2. ``auto`` → no matrix (``auto``: registered from the found seams), even when the
       cell gives one;
    3. ``cell`` → the cell's (``cell``); without one: no matrix and ``why`` says so
       (the scan is held, ``gluekit check --cell`` and ``gluekit scanpath`` refuse);
    4. left out → the cell's when it gives one (``cell``), else ``auto``.
    """
    if recipe_file is not None:
        return recipe_file, "recipe", ""
    word = (choice or "").strip()
    if word == "auto":
        return None, "auto", ""
    if cell is not None:
        rigid = check_rigid(np.asarray(cell, dtype=float), "tracker_from_part", PLACEMENT_RIGID_TOL)
        return rigid, "cell", ""
    if word == "cell":
        why = (
            "nominal.tracker_from_part is `cell`, but the cell gives no "
            "calibration.tracker_from_part (the fixture's placement): nothing placed"
        )
        return None, "cell", why
    return None, "auto", ""


def judge(
    cal: CalibrationFile, limits: CalibrationLimits, now: dt.datetime | None = None
) -> list[str]:
    """Why ``cal`` is outside ``limits`` (empty: within them)."""
    max_rms, max_res = limits.for_kind(cal.kind)
    out = []
    if cal.rms_mm > max_rms:
        out.append(f"rms {cal.rms_mm:.4f} mm exceeds the cell's limit {max_rms} mm")
    worst = max(cal.residuals_mm, default=0.0)
    if worst > max_res:
        i = int(np.argmax(cal.residuals_mm))
        out.append(
            f"residual of input {i + 1} is {worst:.4f} mm, over the cell's per-pose "
            f"limit {max_res} mm"
        )
    now = now or dt.datetime.now(dt.UTC)
    if cal.date is None:
        out.append("no valid date: cannot tell its age (recalibrate)")
    elif cal.date > now + dt.timedelta(days=1):
        out.append(f"dated {cal.date:%Y-%m-%d}, in the future: check the clock that wrote it")
    elif limits.max_age_days is not None:
        age = (now - cal.date).total_seconds() / 86400.0
        if age > limits.max_age_days:
            out.append(
                f"made {age:.0f} days ago, older than the cell's limit "
                f"{limits.max_age_days:g} days: recalibrate"
            )
    return out


def calibration_age_days(date_text: str | None, now: dt.datetime | None = None) -> float | None:
    """Days since an ISO 8601 date (a calibration file's ``date``), None without one."""
    when = _date(date_text)
    return (
        None if when is None else ((now or dt.datetime.now(dt.UTC)) - when).total_seconds() / 86400
    )


#: What a missing transform is taken as, and why that is said once.
_IDENTITY_NOTES = {
    "robot_from_tracker": "the scan is taken as already in the robot frame",
    "flange_from_tcp": "the TCP is taken at the flange",
}


def calibration_transform(ctx: Any, key: str) -> np.ndarray:
    """The run's calibrated 4×4 ``key`` (``robot_from_tracker``, ``flange_from_tcp``), mm.

    The one place a missing calibration becomes the identity: silently where the cell
    says ``calibration: none`` (identity on purpose), else with one warning per run and
    key, however many plugins ask (a cell without calibration holds its scans anyway,
    ``gluekit.release``). A value that is not a rigid transform raises ``ValueError``.
    """
    value = (getattr(ctx, "calibration", None) or {}).get(key)
    if value is not None:
        return check_rigid(value, f"calibration {key}")
    cell = getattr(ctx, "cell", None)
    if not getattr(cell, "calibration_none", False) and hasattr(ctx, "warn"):
        text = f"no {key} in the calibration: {_IDENTITY_NOTES.get(key, 'identity used')}"
        if all(m.text != text for m in getattr(ctx, "messages", [])):
            ctx.warn(text)
    return np.eye(4)
