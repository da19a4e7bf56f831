"""The ``gluekit`` command.

Exit codes (all subcommands):
  0  success; for run/batch: every scan released
  1  a scan was held or failed, or a runtime failure
  2  bad usage, or a recipe/cell/batch file with problems (each printed as
     file:line:column: key: what was expected, what was found)
"""

from __future__ import annotations

import argparse
import logging
import sys
from importlib.metadata import entry_points
from pathlib import Path

from gluekit import __version__
from gluekit.errors import GluekitError, RecipeError
from gluekit.plugin import Plugin
from gluekit.recipe import load_cell, load_recipe
from gluekit.registry import get_registry

EXIT_OK, EXIT_HELD, EXIT_USAGE = 0, 1, 2
COMMAND_GROUP = "gluekit.commands"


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
    b.add_argument("--cell", type=Path, help="cell YAML (else batch.yaml's cell:)")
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

    c = sub.add_parser("check", help="validate recipes (and a cell) without reading scans")
    c.add_argument("recipes", type=Path, nargs="+", help="recipe YAML files")
    c.add_argument("--cell", type=Path, help="cell YAML to validate too")
    c.add_argument("--set", dest="overrides", action="append", default=[], metavar="K=V")

    pl = sub.add_parser("plugins", help="list plugins with their parameters")
    pl.add_argument("name", nargs="?", help="show only this plugin")
    pl.add_argument("--markdown", action="store_true", help="print the recipe reference")

    for ep in sorted(entry_points(group=COMMAND_GROUP), key=lambda e: e.name):
        sub.add_parser(
            ep.name,
            help=f"(from {ep.value.split(':')[0]}) see `gluekit {ep.name} --help`",
            add_help=False,
        )
    sub.add_parser(
        "calibrate",
        help="TCP and tracker→robot calibration; see `gluekit calibrate --help`",
        add_help=False,
    )
    return p


def _params_rows(plugin: Plugin) -> list[tuple[str, str, str, str]]:
    rows = []
    for name, info in plugin.params.model_fields.items():
        ann = getattr(info.annotation, "__name__", str(info.annotation)).replace("typing.", "")
        bounds = [
            f"{sym}{getattr(m, a)}"
            for m in info.metadata
            for a, sym in (("ge", "≥"), ("gt", ">"), ("le", "≤"), ("lt", "<"))
            if getattr(m, a, None) is not None
        ]
        rows.append(
            (name, f"{ann} {' '.join(bounds)}".strip(), repr(info.default), info.description or "")
        )
    return rows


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


def cmd_check(args: argparse.Namespace) -> int:
    problems: list[str] = []
    for path in args.recipes:
        try:
            load_recipe(path, args.overrides)
            print(f"ok: {path}")
        except RecipeError as err:
            problems += [str(p) for p in err.problems]
    if args.cell:
        try:
            load_cell(args.cell)
            print(f"ok: {args.cell}")
        except RecipeError as err:
            problems += [str(p) for p in err.problems]
    for line in problems:
        print(line, file=sys.stderr)
    return EXIT_USAGE if problems else EXIT_OK


def cmd_run(args: argparse.Namespace) -> int:
    from gluekit.orchestrator import run_scan

    recipe = load_recipe(args.recipe, args.overrides)
    cell = load_cell(args.cell) if args.cell else None
    result = run_scan(args.scan, recipe, cell, args.out)
    print(f"{result['status']}: {args.out / result['scan_id']}")
    for reason in result["reasons"]:
        print(f"  - {reason}")
    for name in result.get("outputs", []):
        print(f"  wrote {args.out / result['scan_id'] / name}")
    return EXIT_OK if result["status"] == "released" else EXIT_HELD


def cmd_batch(args: argparse.Namespace) -> int:
    from gluekit.batch import run_batch

    if args.jobs < 1:
        print(f"error: --jobs must be at least 1, got {args.jobs}", file=sys.stderr)
        return EXIT_USAGE
    try:
        summary = run_batch(
            args.folder,
            args.out,
            args.recipe,
            args.cell,
            args.overrides,
            args.force,
            log=lambda line: print(line, flush=True),
            jobs=args.jobs,
            scheduler=args.scheduler,
            ledger_path=args.ledger,
        )
    except (OSError, TimeoutError) as err:  # e.g. no Dask scheduler at that address
        print(f"error: the batch could not run: {err}", file=sys.stderr)
        return EXIT_USAGE
    order = ("released", "held", "failed", "skipped")
    counts = ", ".join(f"{summary.counts.get(s, 0)} {s}" for s in order)
    print(f"batch: {counts} ({summary.unchanged} unchanged) in {summary.seconds:.1f} s")
    for sid, secs in summary.slowest(3):
        print(f"  slowest: {sid} {secs:.1f} s")
    print(f"index: {summary.index}")
    print(f"ledger: {summary.ledger}")
    return EXIT_OK if set(summary.counts) <= {"released"} else EXIT_HELD


def _delegate(command: str, argv: list[str]) -> int | None:
    if command == "calibrate":
        from gluekit.calibrate import main as calibrate_main

        return calibrate_main(argv)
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
        return {"run": cmd_run, "batch": cmd_batch, "check": cmd_check, "plugins": cmd_plugins}[
            args.command
        ](args)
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
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
