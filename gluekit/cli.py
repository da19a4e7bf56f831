"""The ``gluekit`` command.

Exit codes (all subcommands):
  0  success; for run/batch: every scan released
  1  a scan was held or failed, or a runtime failure
  2  bad usage, or a recipe/cell/batch file with problems (each printed as
     file:line:column: key: what was expected, what was found)
  130  interrupted (Ctrl-C); nothing half-written is left

``run``, ``batch``, ``check``, ``plugins`` and ``models`` are defined here; every other
subcommand (``calibrate``, ``simulate``, and those of third-party packages) comes from the
``gluekit.commands`` entry-point group: ``gluekit NAME ARGS`` calls its ``fn(ARGS)`` and
exits with what it returns, and ``gluekit --help`` lists it without importing it.

Every problem is one line on stderr, never a traceback (``--debug`` shows it).
When stdout goes away (``gluekit batch ... | head``) the batch runs to the end
all the same, quietly: its work and ``OUT/batch.log`` are complete, the exit
code is the batch's.
"""

from __future__ import annotations

import argparse
import logging
import os
import re
import stat
import sys
import tempfile
from importlib.metadata import entry_points
from pathlib import Path

from gluekit import __version__
from gluekit.calibration import PLACEMENT_KINDS, calibration_age_days, fixture_placement
from gluekit.errors import GluekitError, Problem, RecipeError
from gluekit.files import file_kind
from gluekit.plugin import Plugin, field_bounds, field_type_name
from gluekit.recipe import Cell, Recipe, load_cell, load_recipe
from gluekit.registry import get_registry
from gluekit.trust import Trust, is_under
from gluekit.yamlpos import load_yaml_raw

EXIT_OK, EXIT_HELD, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
COMMAND_GROUP = "gluekit.commands"
_SCHEDULER = re.compile(r"^((tcp|tls|ws|wss|ucx|inproc)://)?[A-Za-z0-9_.\-\[\]:]+:\d{1,5}/?$")


class _Stdout:
    """Prints that survive a closed pipe: after the first EPIPE, output goes nowhere."""

    gone = False

    def say(self, text: str = "") -> None:
        if self.gone:
            return
        try:
            print(text, flush=True)
        except BrokenPipeError:
            self.close()

    def close(self) -> None:
        """Point fd 1 at /dev/null so nothing (not even the exit flush) raises again."""
        self.gone = True
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            os.close(devnull)
        except (OSError, ValueError):
            pass


OUT = _Stdout()


def _usage(path: object, text: str) -> RecipeError:
    return RecipeError([Problem(str(path), 0, 0, "", text)])


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gluekit",
        description="Laser-tracker scans of stringer panels in; robot sealing programs and QA "
        "reports out.",
        epilog="Exit codes: 0 released/ok, 1 held or failed, 2 bad usage or recipe.",
    )
    p.add_argument("--version", action="version", version=f"gluekit {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="process one scan into OUT/<scan-id>/ (programs, report)")
    r.add_argument("scan", type=Path, help="scan file (.ply, .bag, .e57) or ROS 2 bag folder")
    r.add_argument("--recipe", type=Path, required=True, help="recipe YAML (panel type)")
    r.add_argument("--cell", type=Path, help="cell YAML (robot, post-processor, calibration)")
    r.add_argument("-o", "--out", type=Path, default=Path("out"), help="output folder")
    r.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="K=V",
        help="override a recipe parameter, e.g. extract.min_wall_mm=3",
    )

    b = sub.add_parser("batch", help="process every scan under a folder")
    b.add_argument("folder", type=Path, help="folder tree of scans")
    b.add_argument("--recipe", type=Path, help="recipe for scans no sidecar/batch.yaml names")
    b.add_argument(
        "--cell",
        type=Path,
        action="append",
        default=[],
        help="cell YAML (else batch.yaml's cell:); repeat it to plan every scan for several "
        "cells (outputs in OUT/<scan-id>/<cell>/)",
    )
    b.add_argument("-o", "--out", type=Path, default=Path("out"), help="output folder")
    b.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="K=V",
        help="override a recipe parameter for every scan",
    )
    b.add_argument("--force", action="store_true", help="redo scans already done")
    b.add_argument(
        "-j", "--jobs", type=int, default=1, metavar="N", help="run N scans in local processes"
    )
    b.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run scans on a Dask distributed scheduler, e.g. tcp://10.0.0.5:8786 "
        "(workers must see the scan and output folders at the same paths)",
    )
    b.add_argument("--ledger", type=Path, help="SQLite ledger (default OUT/ledger.sqlite)")
    b.add_argument(
        "--recipes-dir",
        dest="recipes_dirs",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="recipes and cells under DIR may name plugin folders (plugin_paths) when a "
        "sidecar or batch.yaml names them; repeatable",
    )

    c = sub.add_parser("check", help="validate recipes (and a cell) without reading scans")
    c.add_argument("recipes", type=Path, nargs="+", help="recipe YAML files")
    c.add_argument("--cell", type=Path, help="cell YAML to validate too")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V")
    c.add_argument(
        "--load-plugins",
        action="store_true",
        help="import the plugin folders the files name (plugin_paths) and check their "
        "stages too; without it no plugin folder's code runs",
    )

    pl = sub.add_parser("plugins", help="list plugins with their parameters")
    pl.add_argument("name", nargs="?", help="show only this plugin")
    pl.add_argument("--markdown", action="store_true", help="print the recipe reference")
    sub.add_parser("models", help="list the robot models a cell may name under robot.model")

    for ep in sorted(entry_points(group=COMMAND_GROUP), key=lambda e: e.name):
        sub.add_parser(
            ep.name,
            help=f"(from {ep.value.split(':')[0]}) see `gluekit {ep.name} --help`",
            add_help=False,
        )
    return p


def _params_rows(plugin: Plugin) -> list[tuple[str, str, str, str]]:
    rows = []
    for name, info in plugin.params.model_fields.items():
        ann = field_type_name(info).replace("typing.", "")
        bounds = [f"{sym}{val}" for sym, val in field_bounds(info)]
        default = "required" if info.is_required() else repr(info.default)
        rows.append((name, f"{ann} {' '.join(bounds)}".strip(), default, info.description or ""))
    return rows


def cmd_models(args: argparse.Namespace) -> int:
    """The built-in robot models (from the check plugins), one per line."""
    models = get_registry().robot_models()
    for name, title in sorted(models.items()):
        OUT.say(f"{name:24} {title}")
    OUT.say("a cell names one as robot.model (or gives its own robot.urdf)")
    return EXIT_OK


def cmd_plugins(args: argparse.Namespace) -> int:
    reg = get_registry()
    names = [(k, n) for k, n in reg.names() if args.name in (None, n, f"{k}.{n}")]
    if not names:
        print(f"no plugin named {args.name!r}", file=sys.stderr)
        return EXIT_USAGE
    if args.markdown:
        print("# Recipe reference\n\nGenerated by `gluekit plugins --markdown`.\n")
    for kind, name in names:
        try:
            plugin = reg.get(kind, name)
        except GluekitError as err:
            print(f"{kind}.{name}: BROKEN: {err}")
            continue
        if args.markdown:
            print(f"## `{name}` ({kind})\n\n{plugin.summary}\n")
            print("| parameter | type | default | description |\n|---|---|---|---|")
            for row in _params_rows(plugin):
                print(
                    "| "
                    + " | ".join(
                        f"`{row[0]}`" if i == 0 else row[i].replace("|", "\\|") for i in range(4)
                    )
                    + " |"
                )
            print()
        else:
            print(f"{kind}.{name}  {plugin.summary}")
            for pname, typ, default, doc in _params_rows(plugin):
                print(f"    {pname} ({typ}, default {default}): {doc}")
    return EXIT_OK


def _unchecked(items: tuple[str, ...]) -> str:
    if not items:
        return ""
    return f" (not checked, plugin folders not loaded: {', '.join(items)}; see --load-plugins)"


def cmd_check(args: argparse.Namespace) -> int:
    trust = Trust(load=args.load_plugins)
    problems: list[str] = []
    cell: Cell | None = None
    if args.cell:  # first: its plugin folders may serve the recipes
        try:
            cell = load_cell(args.cell, trust=trust)
            OUT.say(f"ok: {args.cell}{_unchecked(cell.unchecked)}")
            for line in _calibration_lines(cell):
                OUT.say(f"    {line}")
        except RecipeError as err:
            problems += [str(p) for p in err.problems]
    for path in args.recipes:
        try:
            recipe = load_recipe(path, args.overrides, trust=trust)
            OUT.say(f"ok: {path}{_unchecked(recipe.unchecked)}")
            for note in recipe.deprecated:
                OUT.say(f"    note: {note}")
            for line in _nominal_lines(recipe, cell):
                OUT.say(f"    {line}")
            problems += [str(p) for p in _placement_problems(recipe, cell)]
        except RecipeError as err:
            problems += [str(p) for p in err.problems]
    for line in problems:
        print(line, file=sys.stderr)
    return EXIT_USAGE if problems else EXIT_OK


def _placement_of(recipe: Recipe, cell: Cell | None) -> tuple[str, str, str]:
    """(recipe's word or file, source ``recipe|cell|auto``, why nothing is placed).

    ``fixture_placement``'s precedence; without ``--cell`` the cell is unknown, so a
    recipe that says ``cell`` or leaves the key out is reported as such.
    """
    p = recipe.nominal.params  # type: ignore[union-attr]
    word = getattr(p, "tracker_from_part", None)
    given = getattr(p, "given_tracker_from_part", None)
    from_cell = cell.calibration.get("tracker_from_part") if cell is not None else None
    _, source, why = fixture_placement(word, given, from_cell)
    return ("(left out)" if word is None else str(word).strip()), source, why


def _nominal_lines(recipe: Recipe, cell: Cell | None = None) -> list[str]:
    """What ``check`` says of a recipe's ``nominal:``: the design, the placement, and why
    ``auto`` would refuse every scan of it (the plugin's ``extras["symmetry"]``)."""
    spec = recipe.nominal
    if spec is None:
        return []
    p = spec.params
    layout = getattr(p, "layout", None)
    word, source, _ = _placement_of(recipe, cell)
    from_cell = "the cell's calibration.tracker_from_part"
    unknown = cell is None and word in ("cell", "(left out)")
    if source == "recipe":
        where = word
    elif unknown:
        where = f"{from_cell} (give --cell)" if word == "cell" else f"{from_cell}, else auto"
    else:
        where = from_cell if source == "cell" else "auto"
    lines = []
    if layout is not None:
        lines.append(
            f"nominal: {len(layout.seams)} design seams ({Path(layout.file).name}), "
            f"placement {where}"
        )
    if word == "auto" and cell is not None and "tracker_from_part" in cell.calibration:
        lines.append(f"note: tracker_from_part: auto: {from_cell} is not used")
    symmetry = get_registry().get(spec.kind, spec.plugin).extras.get("symmetry")
    if source == "auto" and word != "cell" and callable(symmetry) and (why := symmetry(p)):
        lead = f"without {from_cell}, " if unknown else ""
        lines.append(f"warning: tracker_from_part: {lead}auto will refuse every scan: {why}")
    return lines


def _placement_problems(recipe: Recipe, cell: Cell | None) -> list[Problem]:
    """A recipe whose ``nominal.tracker_from_part: cell`` the given cell cannot serve."""
    if recipe.nominal is None or cell is None:
        return []
    _, _, why = _placement_of(recipe, cell)
    if not why:
        return []
    _, marks, _ = load_yaml_raw(recipe.path)
    return [marks.problem(("nominal", "tracker_from_part"), f"{why} (cell {cell.path})")]


def _calibration_lines(cell: Cell) -> list[str]:
    """What ``check`` says of a valid cell's calibration: each file's numbers and age."""
    if cell.calibration_none:
        return ["calibration: none (identity on purpose)"]
    lines = []
    for kind, meta in (cell.calibration.get("meta") or {}).items():
        if kind in PLACEMENT_KINDS:
            lines.append(f"{kind}: the fixture's placement, rigid ({Path(meta['path']).name})")
            continue
        age = calibration_age_days(meta.get("date"))
        when = f", {age:.0f} days old" if age is not None else ""
        lines.append(
            f"{kind}: rms {meta['rms_mm']:.4f} mm, worst {meta['max_residual_mm']:.4f} mm"
            f"{when} ({Path(meta['path']).name})"
        )
    lines += [f"{k}: missing: every scan will be held" for k in cell.missing_calibration()]
    return lines


def _check_scan_path(scan: Path) -> None:
    """RecipeError (exit 2, nothing written) unless ``scan`` is a file or a bag folder."""
    try:
        mode = scan.stat().st_mode
    except OSError as err:
        raise _usage(scan, f"cannot read the scan: {err.strerror}") from err
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        raise _usage(scan, f"{file_kind(mode)}, not a scan file: not read")


def _check_out_folder(out: Path, final: Path, inputs: list[Path | None]) -> None:
    """RecipeError unless ``out`` is a folder we can write and no input lies in ``final``."""
    for path in inputs:
        if path is not None and is_under(path, final):
            raise _usage(path, f"lies inside {final}, which this run replaces: refused")
    if out.exists() and not out.is_dir():
        raise _usage(out, "the output folder exists and is not a folder")
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe-", dir=out)
        os.close(fd)
        Path(probe).unlink()
    except OSError as err:
        raise _usage(out, f"cannot write to the output folder: {err.strerror}") from err


def cmd_run(args: argparse.Namespace) -> int:
    from gluekit.orchestrator import run_scan, scan_id_in

    _check_scan_path(args.scan)
    recipe = load_recipe(args.recipe, args.overrides)
    cell = load_cell(args.cell) if args.cell else None
    sid = scan_id_in(args.out, args.scan)
    _check_out_folder(args.out, args.out / sid, [args.scan, args.recipe, args.cell])
    result = run_scan(args.scan, recipe, cell, args.out, scan_id=sid)
    OUT.say(f"{result['status']}: {args.out / result['scan_id']}")
    for reason in result["reasons"]:
        OUT.say(f"  - {reason}")
    for name in result.get("outputs", []):
        OUT.say(f"  wrote {args.out / result['scan_id'] / name}")
    return EXIT_OK if result["status"] == "released" else EXIT_HELD


def cmd_batch(args: argparse.Namespace) -> int:
    from gluekit.batch import run_batch

    if args.jobs < 1:
        print(f"error: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return EXIT_USAGE
    if args.scheduler is not None and not _SCHEDULER.match(args.scheduler):
        print(
            f"error: --scheduler {args.scheduler!r}: expected an address like tcp://HOST:PORT",
            file=sys.stderr,
        )
        return EXIT_USAGE
    try:
        summary = run_batch(
            args.folder,
            args.out,
            args.recipe,
            args.cell,
            args.overrides,
            args.force,
            log=OUT.say,
            jobs=args.jobs,
            scheduler=args.scheduler,
            ledger_path=args.ledger,
            recipes_dirs=args.recipes_dirs,
        )
    except (OSError, TimeoutError) as err:  # e.g. no Dask scheduler at that address
        print(f"error: the batch could not run: {err}", file=sys.stderr)
        return EXIT_USAGE
    order = (
        "released",
        "held",
        "failed",
        "skipped",
        *(k for k in ("pass", "rework") if k in summary.counts),
    )
    counts = ", ".join(f"{summary.counts.get(s, 0)} {s}" for s in order)
    OUT.say(f"batch: {counts} ({summary.unchanged} unchanged) in {summary.seconds:.1f} s")
    for sid, secs in summary.slowest(3):
        OUT.say(f"  slowest: {sid} {secs:.1f} s")
    OUT.say(f"index: {summary.index}")
    OUT.say(f"ledger: {summary.ledger}")
    return EXIT_OK if set(summary.counts) <= {"released", "pass"} else EXIT_HELD


def _delegate(command: str, argv: list[str]) -> int | None:
    for ep in entry_points(group=COMMAND_GROUP):
        if ep.name == command:
            return int(ep.load()(argv) or 0)
    return None


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
    debug = "--debug" in argv
    rest = [a for a in argv if a != "--debug"]
    try:
        if rest and not rest[0].startswith("-"):
            code = _delegate(rest[0], rest[1:])
            if code is not None:
                return code
        args = _parser().parse_args(rest)
        commands = {
            "run": cmd_run,
            "batch": cmd_batch,
            "check": cmd_check,
            "plugins": cmd_plugins,
            "models": cmd_models,
        }
        return commands[args.command](args)
    except RecipeError as err:
        if debug:
            raise
        for p in err.problems:
            print(str(p), file=sys.stderr)
        return EXIT_USAGE
    except GluekitError as err:
        if debug:
            raise
        print(f"error: {err}", file=sys.stderr)
        return EXIT_HELD
    except KeyboardInterrupt:
        if debug:
            raise
        print(
            "gluekit: interrupted; unfinished scans were discarded (no staging folder "
            "left), finished ones are kept: run the same command again to do the rest",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into `head` and the like
        OUT.close()
        return EXIT_OK
    except OSError as err:  # the disk or the file system, outside any one scan
        if debug:
            raise
        where = f"{err.filename}: " if err.filename else ""
        print(f"error: {where}{err.strerror or err}", file=sys.stderr)
        return EXIT_HELD


if __name__ == "__main__":
    sys.exit(main())
