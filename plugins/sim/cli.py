"""``gluekit simulate SPEC.yaml -o OUTDIR [--format ply,bag1,bag2,e57] [--seed N]``.

Also runnable as ``python -m gluekit_plugins.sim.cli``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gluekit_plugins.sim.simulate import simulate_panel
from gluekit_plugins.sim.spec import PanelSpec
from gluekit_plugins.sim.writers import SUFFIXES, write_outputs
from pydantic import ValidationError


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="gluekit simulate",
        description="Simulate a line-laser scan of a stringer panel and write it with its truth.",
    )
    p.add_argument("specs", nargs="+", type=Path, help="panel spec YAML file(s)")
    p.add_argument("-o", "--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--format",
        default=None,
        help="comma-separated output formats: ply,bag1,bag2,e57 (default: the spec's outputs)",
    )
    p.add_argument("--seed", type=int, default=None, help="override the spec's seed")
    return p


def _formats(text: str | None, spec: PanelSpec) -> tuple[str, ...]:
    if text is None:
        return tuple(spec.outputs.formats)
    fmts = tuple(f.strip() for f in text.split(",") if f.strip())
    bad = [f for f in fmts if f not in SUFFIXES]
    if bad or not fmts:
        raise ValueError(f"--format {text!r}: unknown {bad}; choose from {','.join(SUFFIXES)}")
    return fmts


def main(argv: list[str] | None = None) -> int:
    """Run the simulator CLI; returns the exit code (0 ok, 2 bad spec/arguments)."""
    args = _parser().parse_args(argv)
    for spec_path in args.specs:
        try:
            spec = PanelSpec.from_yaml(spec_path)
            formats = _formats(args.format, spec)
        except (OSError, ValueError, ValidationError) as err:
            sys.stderr.write(f"{spec_path}: {err}\n")
            return 2
        scan = simulate_panel(spec, seed=args.seed)
        written = write_outputs(scan, args.out, formats)
        sys.stdout.write(
            f"{spec_path}: {len(scan.points)} points, {len(scan.truth['seams'])} seams -> "
            + ", ".join(str(w) for w in written)
            + "\n"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
