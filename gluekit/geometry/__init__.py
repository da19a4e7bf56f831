"""Geometry helpers shared by the core and (through ``gluekit.api``) the plugins.

- ``transforms`` — 4×4 homogeneous transforms ``a_from_b`` (make, apply, rigidity check);
- ``rotations`` — rotation conventions of the robot makers (Euler sets, quaternions), degrees;
- ``grid`` — voxel keys and per-voxel grouping of point arrays (mm);
- ``polyline`` — cumulative arc length and even resampling of polylines (mm).

Nothing here imports the rest of gluekit but ``gluekit.types`` (the array alias).
"""
