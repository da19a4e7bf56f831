# Two Z stringers on a flat skin, mild bow, sag and twist. Both seams per stringer are steps.
gluekit: 1
name: z-flat
seed: 101
skin: {shape: flat, length_mm: 150, sag_mm: 1.0, twist_rad: 0.003}
stringers:
  - {profile: z, bow_mm: 1.5}
  - {profile: z, bow_mm: -1.0, web_height_mm: 32, thickness_mm: 2.5}
scanner: {line_pitch_mm: 1.5, point_pitch_mm: 0.4, tilts_deg: [-30, 30]}
outputs: {formats: [ply]}
# The sample cell's tracker stays put (samples/calibration/truth.json); panels come and go.
tracker:
  robot_from_tracker:
   [[-0.8191470537344163, 0.5735824207337673, -0.001144981841196353, 3300.0],
    [-0.5735729419271124, -0.8191181045634988, 0.0077208202529617746, 2500.0],
    [0.003490651415223732, 0.006981217765734763, 0.9999695385116512, 180.0],
    [0.0, 0.0, 0.0, 1.0]]
