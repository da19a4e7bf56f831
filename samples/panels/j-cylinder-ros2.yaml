# Two J stringers on a cylinder, written as a ROS 2 bag (mcap), one PointCloud2 per 25 lines.
gluekit: 1
name: j-cylinder-ros2
seed: 404
skin: {shape: cylinder, hoop_radius_mm: 2500, length_mm: 150, sag_mm: 0.8}
stringers:
  - {profile: j, bow_mm: 1.2}
  - {profile: j, bow_mm: -1.0, mirror: true}
scanner: {line_pitch_mm: 1.5, point_pitch_mm: 0.4, tilts_deg: [-30, 30]}
outputs: {formats: [bag2], lines_per_message: 25}
# The sample cell's tracker stays put (samples/calibration/truth.json); panels come and go.
tracker:
  robot_from_tracker:
   [[-0.8191470537344163, 0.5735824207337673, -0.001144981841196353, 3300.0],
    [-0.5735729419271124, -0.8191181045634988, 0.0077208202529617746, 2500.0],
    [0.003490651415223732, 0.006981217765734763, 0.9999695385116512, 180.0],
    [0.0, 0.0, 0.0, 1.0]]
