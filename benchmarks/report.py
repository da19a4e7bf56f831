"""QA report budget: size and write time of report.html for large synthetic scans.

Run: ``.venv/bin/python benchmarks/report.py [--points 5000000]``. Target: ≤ 8 MB
and ≤ 2 s on the 5-million-point scan. Prints a table.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from gluekit_plugins.reports.qa_html import plugin
from gluekit_testkit.report_synth import SCAN_FROM_PANEL, make_state, panel_cloud

from gluekit.api import Cloud, RunContext, apply_transform


def one(n_points: int, status: str, max_points: int, out: Path) -> tuple[float, float]:
    """Write one report; return (seconds, MB)."""
    state, calib = make_state(status, n_points=2000)
    rng = np.random.default_rng(0)
    state.cloud = Cloud(apply_transform(SCAN_FROM_PANEL, panel_cloud(n_points, rng)))
    ctx = RunContext(scan_path=state.scan_path, out_dir=out, calibration=calib)
    params = plugin.params(max_points=max_points)
    t0 = time.perf_counter()
    plugin.run(state, params, ctx)
    seconds = time.perf_counter() - t0
    return seconds, (out / "report.html").stat().st_size / 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--points", type=int, nargs="*", default=[100_000, 1_000_000, 5_000_000])
    args = ap.parse_args()
    import meshcat  # noqa: F401  (import cost is paid once per process, not per report)

    print(
        f"{'cloud points':>12} {'drawn':>8} {'status':>8} "
        f"{'write s':>8} {'size MB':>8} {'budget':>8}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.points:
            for max_points in (100_000, 200_000):
                for status in ("released", "held"):
                    secs, mb = one(n, status, max_points, Path(tmp))
                    ok = "ok" if secs <= 2.0 and mb <= 8.0 else "OVER"
                    drawn = min(n, max_points)
                    print(f"{n:>12,} {drawn:>8,} {status:>8} {secs:>8.2f} {mb:>8.2f} {ok:>8}")


if __name__ == "__main__":
    main()
