# Two T stringers in the design on a doubly curved skin (hoop 2200 mm, axial 6000 mm)
# with twist; the panel was built without the second (s01 `present: false`): the scan
# passes over its place find bare skin, its seams are in the nominal and not in the
# truth, and `make demo` holds the scan naming both. The sealed corners carry a 0.5 mm
# sealant squeeze-out fillet; the truth is the sharp intersection of skin and flange
# edge, 0.21 mm inside the fillet surface.
gluekit: 1
name: t-double
seed: 303
skin: {shape: double, hoop_radius_mm: 2200, axial_radius_mm: 6000, length_mm: 150, twist_rad: 0.005}
stringers:
  - {profile: t, bow_mm: 2.0, web_height_mm: 25, fillet_radius_mm: 0.5}
  - {profile: t, bow_mm: -0.8, foot_width_mm: 18, fillet_radius_mm: 0.5, present: false}
scanner: {line_pitch_mm: 1.5, point_pitch_mm: 0.4, tilts_deg: [-30, 30]}
outputs: {formats: [ply]}
# The sample cell's tracker stays put (samples/calibration/truth.json); panels come and go.
tracker:
  robot_from_tracker:
   [[-0.8191470537344163, 0.5735824207337673, -0.001144981841196353, 3300.0],
    [-0.5735729419271124, -0.8191181045634988, 0.0077208202529617746, 2500.0],
    [0.003490651415223732, 0.006981217765734763, 0.9999695385116512, 180.0],
    [0.0, 0.0, 0.0, 1.0]]
