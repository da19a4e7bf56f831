gluekit: 1
name: stringer-panel
description: Any (mixed) stringer panel; seals every skin–stringer corner whose wall stands at least 1.5 mm.
units: mm
filters:
  # Voxel first (0.35 mm: seam accuracy unchanged in benchmarks/seams.py, half the points
  # for every later stage), then 2 mm / 5 neighbours: removes isolated outliers and stray
  # points, and keeps the sparse edges of a coarse scan (1.5 mm line pitch).
  - {plugin: voxel_grid, size_mm: 0.35}
  - {plugin: radius_outlier, radius_mm: 2.0, min_neighbors: 5}
extract: {plugin: corner, min_wall_mm: 1.5, max_gap_mm: 30}
fit: {plugin: bspline, tolerance_mm: 0.02}
frames: {plugin: bisector}
process: {plugin: bead}
check: [{plugin: reach}]
report: [{plugin: qa_html}]
