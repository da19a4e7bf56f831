"""Helpers that gluekit's tests and benchmarks share, installed as ``gluekit_testkit``
(so a benchmark script imports them without putting ``tests/`` on ``sys.path``).

- ``parsers``: clean-room parsers of the FANUC LS, KUKA KRL and ABB RAPID programs
  (lark grammars, the makers' configuration rules), independent of the posts;
- ``scans``: a stepped plane and a minimal PLY writer, independent of the simulator's;
- ``batch``: a known-answer batch (recipe, cell, scans) on the test plugins of
  ``batch_plugins/``;
- ``report_synth``: a synthetic scan state and result for the QA report;
- ``curves``: seams as B-splines with known normals and a calibrated run context;
- ``browser``: headless Debian chromium (playwright) for the report and index tests;
- ``rotations``: the angle between two transforms' rotations.

Neither ``gluekit`` nor ``gluekit_plugins`` imports it. The parsers need the ``[test]``
extra (lark).
"""
