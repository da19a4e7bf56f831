gluekit: 1
kind: robot_from_tracker
robot_from_tracker:
- [-0.819141366, 0.573590511, -0.001160859, 3299.987592836]
- [-0.573581151, -0.819112378, 0.007718583, 2500.026960355]
- [0.003476433, 0.006988458, 0.999969537, 180.047976857]
- [0.0, 0.0, 0.0, 1.0]
residuals_mm: [0.008882045, 0.011070802, 0.004645928, 0.006041837, 0.012702659, 0.008407718]
rms_mm: 0.009051603
inputs:
- {path: nozzle_00.ply, sha256: 1f232e0e4a553eba66356498e52581095c3eb0b8f61d989cc4c129c1c931092d}
- {path: nozzle_01.ply, sha256: 7db70c590e276aa6f26fbcb92786e60f47c63784a11c3504ee56b3784b154426}
- {path: nozzle_02.ply, sha256: 0cf1a74acf37ef3fdd8f83aa8a152a5196ba09049b6238b7d27f3ea4c2f0c3a8}
- {path: nozzle_03.ply, sha256: aaa7525f7f9c0295cc167064915388dc296f7c346f816dbfca4bf9f01dfdd191}
- {path: nozzle_04.ply, sha256: 33902be3400bd4341fb99f4a84b51e2c5174da789020515809e9ba5a00c1be7e}
- {path: nozzle_05.ply, sha256: d252239f19304967426f3eac063e7c912fec555773daa8129c671044f6d81910}
- {path: nozzle_poses.csv, sha256: 87fb6df5d1234e139ad1e40bb4b303648bf8001189eefec1321493c4c3e0a1a3}
- {path: flange_from_tcp.yaml, sha256: 14cffa4bf8f2311e5adfcaa7b4fbc03f8589151ec3980368d8aa02171fa93106}
date: '2026-12-13T04:04:57Z'
versions: {gluekit: 0.1.0, numpy: 2.4.6}
details:
  method: nozzle_circle + tracker_svd (paper Eq. 6-12)
  convention: fanuc_wpr
  outliers: []
  spread_mm: 195.73992768
  scans:
  - scan: nozzle_00.ply
    centre_in_tracker: [2731.500223183, 1282.228869163, 780.086534597]
    axis_in_tracker: [0.150190951, 0.184771333, -0.971237475]
    diameter_mm: 4.028042234
    circle_rms_mm: 0.038022793
    centre_sigma_mm: 0.001246906
    arc_coverage_deg: 352.8
  - scan: nozzle_01.ply
    centre_in_tracker: [2971.104956744, 1021.407988492, 614.511899765]
    axis_in_tracker: [0.394882508, 0.337963655, -0.854311637]
    diameter_mm: 4.023391444
    circle_rms_mm: 0.033939599
    centre_sigma_mm: 0.001076679
    arc_coverage_deg: 352.653061224
  - scan: nozzle_02.ply
    centre_in_tracker: [2665.931926441, 955.509352788, 541.620955523]
    axis_in_tracker: [0.076397915, 0.346293144, -0.935010383]
    diameter_mm: 4.012768615
    circle_rms_mm: 0.03627953
    centre_sigma_mm: 0.001625163
    arc_coverage_deg: 280.8
  - scan: nozzle_03.ply
    centre_in_tracker: [2708.959417524, 733.540376414, 528.154236059]
    axis_in_tracker: [-0.160857788, -0.106936771, -0.981167314]
    diameter_mm: 4.021936685
    circle_rms_mm: 0.038887522
    centre_sigma_mm: 0.001227967
    arc_coverage_deg: 345.882352941
  - scan: nozzle_04.ply
    centre_in_tracker: [2475.543380478, 943.511043813, 941.881192018]
    axis_in_tracker: [-0.1421731, 0.46840818, -0.871998043]
    diameter_mm: 4.02006519
    circle_rms_mm: 0.03778969
    centre_sigma_mm: 0.001145803
    arc_coverage_deg: 352.8
  - scan: nozzle_05.ply
    centre_in_tracker: [2640.759079923, 1133.443256687, 554.865632472]
    axis_in_tracker: [0.012442308, -0.328164481, -0.944538651]
    diameter_mm: 4.022489064
    circle_rms_mm: 0.035742084
    centre_sigma_mm: 0.001114658
    arc_coverage_deg: 352.8
  warnings: ["nozzle_02.ply: partial view, 281\xB0 of the edge seen"]
