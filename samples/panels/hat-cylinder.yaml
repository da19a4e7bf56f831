# Two hat stringers on a fuselage-like cylinder (hoop radius 1800 mm). s00 has foot
# flanges (two step seams); s01 has none, so its outer walls meet the skin (two web seams).
# Scanned denser (1.0 mm lines, 0.3 mm points): the foot-flange steps beside a sloped hat
# wall are short and, at 1.5 mm line pitch, too sparse to place one seam within 0.1 mm.
gluekit: 1
name: hat-cylinder
seed: 202
skin: {shape: cylinder, hoop_radius_mm: 1800, length_mm: 150, sag_mm: 0.5}
stringers:
  - {profile: hat, bow_mm: 1.0}
  - {profile: hat, foot_width_mm: 0, bow_mm: -1.5, crown_width_mm: 26}
scanner: {line_pitch_mm: 1.0, point_pitch_mm: 0.3, tilts_deg: [-30, 30]}
outputs: {formats: [ply]}
# The sample cell's tracker stays put (samples/calibration/truth.json); panels come and go.
tracker:
  robot_from_tracker:
   [[-0.8191470537344163, 0.5735824207337673, -0.001144981841196353, 3300.0],
    [-0.5735729419271124, -0.8191181045634988, 0.0077208202529617746, 2500.0],
    [0.003490651415223732, 0.006981217765734763, 0.9999695385116512, 180.0],
    [0.0, 0.0, 0.0, 1.0]]
