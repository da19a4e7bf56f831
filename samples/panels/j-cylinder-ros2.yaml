# Two J stringers on a cylinder, written as a ROS 2 bag (mcap), one PointCloud2 per 25 lines.
gluekit: 1
name: j-cylinder-ros2
seed: 404
skin: {shape: cylinder, hoop_radius_mm: 2500, length_mm: 190, sag_mm: 0.8}
stringers:
  - {profile: j, bow_mm: 1.2}
  - {profile: j, bow_mm: -1.0, mirror: true}
scanner: {line_pitch_mm: 2.0, point_pitch_mm: 0.5, tilts_deg: [-30, 30]}
outputs: {formats: [bag2], lines_per_message: 25}
