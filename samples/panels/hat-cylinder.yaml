# Two hat stringers on a fuselage-like cylinder (hoop radius 1800 mm). s00 has foot
# flanges (two step seams); s01 has none, so its outer walls meet the skin (two web seams).
gluekit: 1
name: hat-cylinder
seed: 202
skin: {shape: cylinder, hoop_radius_mm: 1800, length_mm: 190, sag_mm: 0.5}
stringers:
  - {profile: hat, bow_mm: 1.0}
  - {profile: hat, foot_width_mm: 0, bow_mm: -1.5, crown_width_mm: 26}
scanner: {line_pitch_mm: 2.0, point_pitch_mm: 0.5, tilts_deg: [-30, 30]}
outputs: {formats: [ply]}
