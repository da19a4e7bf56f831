"""gluekit: laser-tracker scans of stringer panels in, robot sealing programs and QA reports out.

Importing gluekit before numpy sets ``OPENBLAS_NUM_THREADS=1`` unless it is set already:
the stages split their work themselves (forked fits, KD-tree queries on every core), and
their BLAS calls are small or tall-and-thin — an (N, 3) @ (3, 3) product of 2.8 M points
took 0.4-1.2 s with OpenBLAS's two threads on this 2-core machine under load and 0.03 s
with one (the same bits). It also makes the last bits of reductions over millions of
points (their blocking) the same on every machine, whatever its core count.
"""

import os as _os

_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

__version__ = "0.1.0"
