gluekit: 1
kind: flange_from_tcp
flange_from_tcp:
- [1.0, 0.0, 0.0, 8.000833606]
- [0.0, 1.0, 0.0, -5.009382501]
- [0.0, 0.0, 1.0, 309.979113882]
- [0.0, 0.0, 0.0, 1.0]
residuals_mm: [0.02698654, 0.021535704, 0.01004056, 0.033342091, 0.019812968, 0.016711105]
rms_mm: 0.022643552
inputs:
- {path: touch_poses.csv, sha256: 3519606f58ae4441491430408b074a6258098a4f0a7f1a7caa3b6a6d2a84c440}
date: '2026-12-13T02:56:11Z'
versions: {gluekit: 0.1.0, numpy: 2.4.6}
details:
  method: tcp4 (paper Eq. 2-5)
  convention: fanuc_wpr
  point_in_robot: [1399.986269264, 199.998265544, 300.023801763]
  condition_number: 2.291149599
  warnings: []
