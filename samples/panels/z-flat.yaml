# Two Z stringers on a flat skin, mild bow, sag and twist. Both seams per stringer are steps.
gluekit: 1
name: z-flat
seed: 101
skin: {shape: flat, length_mm: 190, sag_mm: 1.0, twist_rad: 0.003}
stringers:
  - {profile: z, bow_mm: 1.5}
  - {profile: z, bow_mm: -1.0, web_height_mm: 32, thickness_mm: 2.5}
scanner: {line_pitch_mm: 2.0, point_pitch_mm: 0.5, tilts_deg: [-30, 30]}
outputs: {formats: [ply]}
