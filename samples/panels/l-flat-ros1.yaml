# Two L stringers on a flat skin, written as a ROS 1 bag. s01 has no heel: its web meets
# the skin directly (right seam kind web, wall 28 mm); s00's seams are both steps.
gluekit: 1
name: l-flat-ros1
seed: 505
skin: {shape: flat, length_mm: 150, sag_mm: 1.5}
stringers:
  - {profile: l, bow_mm: -1.2}
  - {profile: l, heel_mm: 0, bow_mm: 1.0}
scanner: {line_pitch_mm: 1.5, point_pitch_mm: 0.4, tilts_deg: [-30, 30]}
outputs: {formats: [bag1]}
# The sample cell's tracker stays put (samples/calibration/truth.json); panels come and go.
tracker:
  robot_from_tracker:
   [[-0.8191470537344163, 0.5735824207337673, -0.001144981841196353, 3300.0],
    [-0.5735729419271124, -0.8191181045634988, 0.0077208202529617746, 2500.0],
    [0.003490651415223732, 0.006981217765734763, 0.9999695385116512, 180.0],
    [0.0, 0.0, 0.0, 1.0]]
