# The L-stringer recipe without its nominal layout (that is the sample panel type's design;
# the inspection tests simulate other L panels).
gluekit: 1
name: l-stringer-any
description: "L stringers: foot-flange step and heel step (or the web where it stands on the skin)."
units: mm
filters:
  # Voxel first (0.5 mm: seam RMS 4-8 µm, max < 0.05 mm in benchmarks/seams.py, and a
  # quarter of the points for every later stage), then outliers: 3 neighbours within
  # 2 mm removes isolated outliers and stray points and keeps the sparse edges of a
  # coarse scan (1.5 mm line pitch).
  - {plugin: voxel_grid, size_mm: 0.5}
  - {plugin: radius_outlier, radius_mm: 2.0, min_neighbors: 3}
extract: {plugin: corner, min_wall_mm: 1.5, max_gap_mm: 30}
fit: {plugin: bspline, tolerance_mm: 0.02, parametrisation: chord, corrections: 2}
frames: {plugin: bisector}
process: {plugin: bead}
checks: [{plugin: reach}]
reports: [{plugin: qa_html}]
