"""``gluekit calibrate``: TCP (4-point) and tracker→robot (nozzle scans + SVD) calibration.

::

    gluekit calibrate tcp POSES.csv -o flange_from_tcp.yaml
    gluekit calibrate nozzle SCAN1.ply SCAN2.ply ... --poses POSES.csv --tcp tcp.yaml \\
        -o robot_from_tracker.yaml [--touch TOUCH.csv --refine --tcp-out tcp_refined.yaml]

POSES.csv holds one flange pose per row as the controller reports it, after a header
that names the convention: ``x,y,z,w,p,r`` (FANUC, R = Rz(r)·Ry(p)·Rx(w)), ``x,y,z,a,b,c``
(KUKA, R = Rz(a)·Ry(b)·Rx(c)), ``x,y,z,q1,q2,q3,q4`` (ABB, the robtarget's quaternion,
scalar first), or the 16 columns ``m00..m33`` of the 4×4; mm and degrees. ``nozzle``
takes one scan per row, in order: ``nozzle_circle`` fits each end-face centre (tracker
frame), the TCP maps each flange pose to the same point in the robot frame, and
``tracker_svd`` solves ``robot_from_tracker``. ``--refine`` then runs the joint least
squares (``refine``) over the scans and, with ``--touch``, the 4-point poses as well.

Output files follow docs/architecture.md ("Calibration files"): the 4×4 (mm), one
residual per input, rms, the inputs' sha256, date and versions; ``details`` holds
the rest (condition number, outliers, per-scan fits, refine movement).
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import logging
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import ValidationError

from gluekit import __version__
from gluekit.atomic import write_text
from gluekit.calibrate_gate import convention_hint, residual_problems
from gluekit.calibration import CalibrationLimits, judge, read_calibration_file
from gluekit.errors import GluekitError, InputError
from gluekit.files import sha256_file
from gluekit.geometry.rotations import (
    rotation_from_abb_quaternion,
    rotation_from_fanuc_wpr_deg,
    rotation_from_kuka_abc_deg,
)
from gluekit.plugin import Plugin, RunContext
from gluekit.yamlpos import load_yaml

FANUC_HEADER = ("x", "y", "z", "w", "p", "r")
KUKA_HEADER = ("x", "y", "z", "a", "b", "c")
ABB_HEADER = ("x", "y", "z", "q1", "q2", "q3", "q4")
#: An ABB quaternion is shown with 6 decimals: a norm this far from 1 is a wrong column.
QUAT_NORM_TOL = 1e-3
MATRIX_HEADER = tuple(f"m{i}{j}" for i in range(4) for j in range(4))


def _plugin(kind: str, name: str) -> Plugin:
    """The plugin from the registry (entry points)."""
    from gluekit.registry import get_plugin

    return get_plugin(kind, name)


def _context() -> RunContext:
    """A run context whose warnings are collected, not logged: the command prints them once."""
    logger = logging.getLogger("gluekit.calibrate")
    logger.propagate = False
    if not logger.handlers:
        logger.addHandler(logging.NullHandler())
    return RunContext(logger=logger)


def _run(kind: str, name: str, inputs: Any, ctx: RunContext, **params: Any) -> Any:
    plugin = _plugin(kind, name)
    ctx.stage = f"{kind}.{name}"
    return plugin.run(inputs, plugin.params(**params), ctx)


def read_poses_csv(path: Path) -> tuple[np.ndarray, str]:
    """(N, 4, 4) ``robot_from_flange`` from a poses CSV and its convention name.

    Conventions: ``fanuc_wpr``, ``kuka_abc``, ``abb_quaternion``, ``matrix`` (see the
    module docstring).
    """
    rows, convention = read_pose_rows(path)
    return poses_from_rows(rows, convention), convention


def poses_from_rows(rows: np.ndarray, convention: str) -> np.ndarray:
    """(N, 4, 4) ``robot_from_flange`` from a poses CSV's numbers read as ``convention``."""
    return np.array([_pose(list(r), convention) for r in rows])


def read_pose_rows(path: Path) -> tuple[np.ndarray, str]:
    """The numbers of a poses CSV, (N, 6) or (N, 16), and the convention its header names."""
    path = Path(path)
    try:
        rows = [r for r in csv.reader(path.read_text(encoding="utf-8").splitlines()) if r]
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read the poses CSV: {err}") from err
    if not rows:
        raise InputError(f"{path}: empty poses CSV; expected a header such as x,y,z,w,p,r")
    header = tuple(c.strip().lower() for c in rows[0])
    kinds = {
        FANUC_HEADER: "fanuc_wpr",
        KUKA_HEADER: "kuka_abc",
        ABB_HEADER: "abb_quaternion",
        MATRIX_HEADER: "matrix",
    }
    if header not in kinds:
        raise InputError(
            f"{path}: line 1: header {','.join(header)!r} is none of 'x,y,z,w,p,r' (FANUC), "
            "'x,y,z,a,b,c' (KUKA), 'x,y,z,q1,q2,q3,q4' (ABB) or 'm00,...,m33' (4x4)"
        )
    convention = kinds[header]
    poses = []
    for line, row in enumerate(rows[1:], start=2):
        try:
            vals = [float(v) for v in row]
        except ValueError as err:
            raise InputError(f"{path}: line {line}: not a number: {err}") from err
        if len(vals) != len(header) or not np.all(np.isfinite(vals)):
            raise InputError(
                f"{path}: line {line}: expected {len(header)} finite numbers, got {row!r}"
            )
        if convention == "abb_quaternion" and abs(np.linalg.norm(vals[3:]) - 1.0) > QUAT_NORM_TOL:
            raise InputError(
                f"{path}: line {line}: q1..q4 have norm {np.linalg.norm(vals[3:]):.4f}, "
                "expected a unit quaternion as the controller shows it"
            )
        poses.append(vals)
    if not poses:
        raise InputError(f"{path}: no poses after the header")
    return np.array(poses, dtype=float), convention


def _pose(vals: list[float], convention: str) -> np.ndarray:
    if convention == "matrix":
        return np.asarray(vals, dtype=float).reshape(4, 4)
    out = np.eye(4)
    if convention == "fanuc_wpr":
        out[:3, :3] = rotation_from_fanuc_wpr_deg(*vals[3:])
    elif convention == "abb_quaternion":
        out[:3, :3] = rotation_from_abb_quaternion(vals[3:])
    else:
        out[:3, :3] = rotation_from_kuka_abc_deg(*vals[3:])
    out[:3, 3] = vals[:3]
    return out


def read_calibration(path: Path, key: str, limits: CalibrationLimits) -> np.ndarray:
    """The 4×4 under ``key`` in a calibration file that meets ``limits``."""
    try:
        cal = read_calibration_file(Path(path), key)
    except ValueError as err:
        raise InputError(f"{path}: {err}") from err
    problems = judge(cal, limits)
    if problems:
        raise InputError(f"{path}: {'; '.join(problems)}")
    return cal.matrix


def _plain(value: Any) -> Any:
    """numpy values → plain Python (for YAML)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.bool_ | bool):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating | float):
        return round(float(value), 9)
    return value


def write_calibration(
    out: Path,
    kind: str,
    matrix: np.ndarray,
    residuals: Any,
    rms: float,
    inputs: list[Path],
    details: dict[str, Any],
) -> Path:
    """Write a calibration YAML (docs/architecture.md) atomically; paths relative to it."""
    out = Path(out)
    doc = {
        "gluekit": 1,
        "kind": kind,
        kind: _plain(np.asarray(matrix)),
        "residuals_mm": _plain(np.asarray(residuals)),
        "rms_mm": _plain(rms),
        "inputs": [
            {"path": os.path.relpath(p.resolve(), out.resolve().parent), "sha256": sha256_file(p)}
            for p in inputs
        ],
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "versions": {"gluekit": __version__, "numpy": np.__version__},
        "details": _plain(details),
    }
    return write_text(out, yaml.safe_dump(doc, sort_keys=False, width=100, default_flow_style=None))


def _say(text: str) -> None:
    sys.stdout.write(text + "\n")


def limits_for(args: argparse.Namespace) -> CalibrationLimits:
    """The limits a new calibration must meet: the cell's (``--cell``), then the flags."""
    base: dict[str, Any] = {}
    if args.cell is not None:
        data, marks = load_yaml(args.cell)
        raw = (data.get("calibration") if isinstance(data, dict) else None) or {}
        base = dict(raw.get("limits") or {}) if isinstance(raw, dict) else {}
        try:
            CalibrationLimits.model_validate(base)
        except ValidationError as err:
            line, _ = marks.at(("calibration", "limits"))
            first = err.errors()[0]
            raise InputError(
                f"{args.cell}:{line}: calibration.limits: {first['msg']} ({first['loc']})"
            ) from err
    prefix = "tcp" if args.command == "tcp" else "tracker"
    if args.max_rms_mm is not None:
        base[f"{prefix}_max_rms_mm"] = args.max_rms_mm
    if args.max_residual_mm is not None:
        base[f"{prefix}_max_residual_mm"] = args.max_residual_mm
    return CalibrationLimits.model_validate(base)


def _gate(
    kind: str,
    res: dict[str, Any],
    args: argparse.Namespace,
    labels: list[str],
    hint: Callable[[], str | None],
) -> int:
    """0 when ``res`` meets the limits; else print why (and a hint) and return 1."""
    problems = residual_problems(
        kind, np.asarray(res["residuals_mm"]), float(res["rms_mm"]), limits_for(args), labels
    )
    if not problems:
        return 0
    sys.stderr.write(
        f"gluekit calibrate {args.command}: {kind} NOT written to {args.output}: "
        + "; ".join(problems)
        + "\n"
    )
    text = hint()
    if text:
        sys.stderr.write(f"gluekit calibrate {args.command}: {text}\n")
    return 1


def _row_labels(path: Path, n: int) -> list[str]:
    return [f"pose {i + 1} ({path.name} line {i + 2})" for i in range(n)]


def cmd_tcp(args: argparse.Namespace) -> int:
    """``calibrate tcp``: 4-point TCP from a poses CSV."""
    rows, convention = read_pose_rows(args.poses)
    poses = poses_from_rows(rows, convention)
    ctx = _context()
    res = _run("calibrator", "tcp4", {"flange_poses": poses}, ctx, max_condition=args.max_condition)

    def solve(conv: str, trial: np.ndarray) -> float:
        again = _run("calibrator", "tcp4", {"flange_poses": poses_from_rows(trial, conv)}, ctx)
        return float(again["rms_mm"])

    labels = _row_labels(args.poses, len(poses))
    hint = lambda: convention_hint(rows, convention, float(res["rms_mm"]), solve)  # noqa: E731
    if _gate("flange_from_tcp", res, args, labels, hint):
        return 1
    details = {
        "method": "tcp4 (paper Eq. 2-5)",
        "convention": convention,
        "point_in_robot": res["point_in_robot"],
        "condition_number": res["condition_number"],
        "warnings": res["warnings"],
    }
    write_calibration(
        args.output,
        "flange_from_tcp",
        res["flange_from_tcp"],
        res["residuals_mm"],
        res["rms_mm"],
        [args.poses],
        details,
    )
    t = res["flange_from_tcp"][:3, 3]
    _say(
        f"flange_from_tcp: t = ({t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f}) mm from {len(poses)} "
        f"poses; rms {res['rms_mm']:.4f} mm, condition {res['condition_number']:.2f}"
    )
    for w in res["warnings"]:
        _say(f"warning: {w}")
    _say(f"wrote {args.output}")
    return 0


def _fit_scans(scans: list[Path], ctx: RunContext, args: argparse.Namespace) -> list[dict]:
    loader = _plugin("loader", "ply")
    fits = []
    for path in scans:
        ctx.stage = "loader.ply"
        cloud = loader.run(path, loader.params(), ctx)
        fit = _run(
            "calibrator",
            "nozzle_circle",
            {"cloud": cloud, "name": str(path)},
            ctx,
            **({"face_diameter_mm": args.face_diameter} if args.face_diameter is not None else {}),
        )
        fits.append(fit)
    return fits


def _scan_details(scans: list[Path], fits: list[dict]) -> list[dict[str, Any]]:
    keys = (
        "centre_in_tracker",
        "axis_in_tracker",
        "diameter_mm",
        "circle_rms_mm",
        "centre_sigma_mm",
        "arc_coverage_deg",
    )
    return [{"scan": p.name, **{k: f[k] for k in keys}} for p, f in zip(scans, fits, strict=True)]


def cmd_nozzle(args: argparse.Namespace) -> int:
    """``calibrate nozzle``: robot_from_tracker from nozzle scans, poses and the TCP."""
    rows, convention = read_pose_rows(args.poses)
    poses = poses_from_rows(rows, convention)
    if len(poses) != len(args.scans):
        raise InputError(
            f"{args.poses}: {len(poses)} poses but {len(args.scans)} scans were given; "
            "give one scan per row, in order"
        )
    tcp = read_calibration(args.tcp, "flange_from_tcp", limits_for(args))
    ctx = _context()
    fits = _fit_scans(args.scans, ctx, args)
    centres = np.array([f["centre_in_tracker"] for f in fits])
    tips = poses[:, :3, :3] @ tcp[:3, 3] + poses[:, :3, 3]
    svd = _run(
        "calibrator", "tracker_svd", {"points_in_tracker": centres, "points_in_robot": tips}, ctx
    )
    result, residuals, rms = svd["robot_from_tracker"], svd["residuals_mm"], svd["rms_mm"]
    inputs = [*args.scans, args.poses, args.tcp]
    details: dict[str, Any] = {
        "method": "nozzle_circle + tracker_svd (paper Eq. 6-12)",
        "convention": convention,
        "outliers": svd["outliers"],
        "spread_mm": svd["spread_mm"],
        "scans": _scan_details(args.scans, fits),
    }
    if args.refine:
        result, residuals, rms = _refine(args, poses, centres, tcp, svd, ctx, details, inputs)

    def solve(conv: str, trial: np.ndarray) -> float:
        p = poses_from_rows(trial, conv)
        pts = p[:, :3, :3] @ tcp[:3, 3] + p[:, :3, 3]
        inp = {"points_in_tracker": centres, "points_in_robot": pts}
        return float(_run("calibrator", "tracker_svd", inp, ctx)["rms_mm"])

    labels = [f"scan {p.name} (pose line {i + 2})" for i, p in enumerate(args.scans)]
    checked = {"residuals_mm": residuals, "rms_mm": rms}
    hint = lambda: convention_hint(rows, convention, float(rms), solve)  # noqa: E731
    if _gate("robot_from_tracker", checked, args, labels, hint):
        return 1
    details["warnings"] = [m.text for m in ctx.messages if m.level == "warning"]
    write_calibration(args.output, "robot_from_tracker", result, residuals, rms, inputs, details)
    _say(
        f"robot_from_tracker from {len(centres)} nozzle scans: rms {rms:.4f} mm, "
        f"max {np.max(residuals):.4f} mm, outliers {svd['outliers'] or 'none'}"
    )
    for w in details["warnings"]:
        _say(f"warning: {w}")
    _say(f"wrote {args.output}")
    return 0


def _refine(
    args: argparse.Namespace,
    poses: np.ndarray,
    centres: np.ndarray,
    tcp: np.ndarray,
    svd: dict,
    ctx: RunContext,
    details: dict,
    inputs: list[Path],
) -> tuple[np.ndarray, np.ndarray, float]:
    inp: dict[str, Any] = {
        "flange_poses": poses,
        "points_in_tracker": centres,
        "flange_from_tcp": tcp,
        "used": svd["used"],
        "robot_from_tracker": svd["robot_from_tracker"],
    }
    if args.touch:
        inp["touch_poses"] = read_poses_csv(args.touch)[0]
        inputs.append(args.touch)
    ref = _run("calibrator", "refine", inp, ctx)
    details["refine"] = {
        "moved": ref["moved"],
        "sigma": ref["sigma"],
        "flange_from_tcp": ref["flange_from_tcp"],
        "touch_residuals_mm": ref["touch_residuals_mm"],
    }
    _say("refine moved: " + ", ".join(f"{k} {v:.4f}" for k, v in ref["moved"].items()))
    if args.tcp_out:
        res = np.concatenate([ref["residuals_mm"][svd["used"]], ref["touch_residuals_mm"]])
        info = {
            "method": "refine (joint least squares of TCP and robot_from_tracker)",
            "residuals": "nozzle scans used, then touch poses",
            "moved": ref["moved"],
            "sigma": ref["sigma"],
        }
        write_calibration(
            args.tcp_out,
            "flange_from_tcp",
            ref["flange_from_tcp"],
            res,
            float(np.sqrt(np.mean(res**2))),
            inputs,
            info,
        )
        _say(f"wrote {args.tcp_out}")
    return ref["robot_from_tracker"], ref["residuals_mm"], ref["rms_mm"]


def _plain_help(doc: str) -> str:
    """The module docstring as terminal text: no reST double backquotes or ``::`` markers."""
    text = doc.replace("``", "").replace("::\n", "\n")
    return "\n".join(
        line.rstrip(":") if line.strip() == "::" else line for line in text.splitlines()
    )


def build_parser() -> argparse.ArgumentParser:
    """The ``gluekit calibrate`` argument parser."""
    p = argparse.ArgumentParser(
        prog="gluekit calibrate",
        description=_plain_help(__doc__ or ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("tcp", help="4-point TCP from flange poses touching one point")
    t.add_argument(
        "poses", type=Path, help="CSV: x,y,z,w,p,r | x,y,z,a,b,c | x,y,z,q1,q2,q3,q4 | m00..m33"
    )
    t.add_argument("-o", "--output", type=Path, required=True, help="flange_from_tcp YAML")
    t.add_argument(
        "--max-condition", type=float, default=20.0, help="warn above this condition number"
    )
    _limit_flags(t, "touch pose")
    n = sub.add_parser("nozzle", help="robot_from_tracker from nozzle scans at flange poses")
    n.add_argument("scans", type=Path, nargs="+", help="nozzle scans (PLY), one per pose")
    n.add_argument("--poses", type=Path, required=True, help="flange poses CSV, one per scan")
    n.add_argument("--tcp", type=Path, required=True, help="flange_from_tcp YAML")
    n.add_argument("-o", "--output", type=Path, required=True, help="robot_from_tracker YAML")
    n.add_argument(
        "--face-diameter",
        type=float,
        default=None,
        help="nominal end-face diameter (mm); others are refused",
    )
    n.add_argument(
        "--refine",
        action="store_true",
        help="joint least squares of TCP and robot_from_tracker (casadi)",
    )
    n.add_argument(
        "--touch", type=Path, default=None, help="with --refine: the 4-point touch poses CSV"
    )
    n.add_argument(
        "--tcp-out",
        type=Path,
        default=None,
        help="with --refine: write the refined flange_from_tcp here",
    )
    _limit_flags(n, "nozzle scan")
    return p


def _limit_flags(p: argparse.ArgumentParser, what: str) -> None:
    """The quality-gate flags: a calibration outside them is not written (exit 1)."""
    p.add_argument(
        "--cell",
        type=Path,
        default=None,
        help="take the limits from this cell's calibration.limits",
    )
    p.add_argument(
        "--max-rms-mm", type=float, default=None, help="largest RMS residual (default 0.1 mm)"
    )
    p.add_argument(
        "--max-residual-mm",
        type=float,
        default=None,
        help=f"largest residual of any {what} (default 0.25 mm)",
    )


#: Command-line option → (calibrator whose parameter model bounds it, parameter name).
_OPTION_PARAMS = {
    "max_condition": ("--max-condition", "tcp4", "max_condition"),
    "face_diameter": ("--face-diameter", "nozzle_circle", "face_diameter_mm"),
}


def check_args(args: argparse.Namespace) -> str:
    """Why the arguments cannot be used ("" when they can), before any file is read.

    Numbers are checked against the calibrator's own parameter bounds; an output
    may not be a folder nor any of the inputs (``-o`` equal to ``--tcp`` would
    overwrite the TCP the result is computed from).
    """
    from pydantic import ValidationError

    for attr, (option, name, param) in _OPTION_PARAMS.items():
        value = getattr(args, attr, None)
        if value is None:
            continue
        try:
            _plugin("calibrator", name).params(**{param: value})
        except ValidationError as err:
            return f"{option} {value:g}: {err.errors()[0]['msg'].lower()}"
    inputs = [getattr(args, k, None) for k in ("poses", "tcp", "touch")]
    inputs += list(getattr(args, "scans", None) or [])
    outputs = [("-o", args.output), ("--tcp-out", getattr(args, "tcp_out", None))]
    for option, out in outputs:
        if out is None:
            continue
        if out.is_dir():
            return f"{option} {out}: is a folder; give the calibration file to write"
        for path in inputs:
            if path is not None and path.resolve() == out.resolve():
                return f"{option} {out}: is also an input; it would be overwritten"
    if (
        args.command == "nozzle"
        and args.tcp_out
        and args.tcp_out.resolve() == args.output.resolve()
    ):
        return f"--tcp-out {args.tcp_out}: same file as -o"
    return ""


def main(argv: list[str]) -> int:
    """Entry point of ``gluekit calibrate``; returns the exit code (1 failure, 2 usage)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as err:
        return int(err.code or 0)
    why = check_args(args)
    if why:
        sys.stderr.write(f"gluekit calibrate {args.command}: {why}\n")
        return 2
    try:
        return cmd_tcp(args) if args.command == "tcp" else cmd_nozzle(args)
    except GluekitError as err:
        sys.stderr.write(f"gluekit calibrate {args.command}: {err}\n")
        return 1
    except OSError as err:  # e.g. the output folder cannot be written
        sys.stderr.write(
            f"gluekit calibrate {args.command}: {err.filename or ''}: {err.strerror}\n"
        )
        return 1
