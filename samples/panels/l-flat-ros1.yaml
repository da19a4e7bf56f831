# Two L stringers on a flat skin, written as a ROS 1 bag. s01 has no heel: its web meets
# the skin directly (right seam kind web, wall 28 mm); s00's seams are both steps.
gluekit: 1
name: l-flat-ros1
seed: 505
skin: {shape: flat, length_mm: 190, sag_mm: 1.5}
stringers:
  - {profile: l, bow_mm: -1.2}
  - {profile: l, heel_mm: 0, bow_mm: 1.0}
scanner: {line_pitch_mm: 2.0, point_pitch_mm: 0.5, tilts_deg: [-30, 30]}
outputs: {formats: [bag1]}
