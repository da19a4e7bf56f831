gluekit: 1
name: fanuc-m900ia
robot:
  model: fanuc_m900ia_260l      # FANUC M-900iA/260L (the paper's cell)
  urdf: null
  world_from_base: null
post:
  plugin: fanuc_ls
  uframe: 1                     # UFRAME_NUM and UF of every P[]
  utool: 1                      # UTOOL_NUM and UT; must hold the calibrated flange_from_tcp
  user_frame: null              # UFRAME[1] as X,Y,Z,W,P,R when it is not the world frame
  gun_do: 1                     # DO[1] opens the gun (TB ... DO[1]=ON/OFF)
  ready_request_do: 2           # DO[2] requests dispense-ready
  ready_di: 1                   # WAIT DI[1]=ON
  cnt: 50
  joint_speed_pct: 30
  config: "N U T, 0, 0, 0"
  max_lines: 9999               # longer programs are split into called sub-programs
  max_name_chars: 36            # set 8 for R-J3iB controllers
calibration:
  robot_from_tracker: ../../samples/calibration/robot_from_tracker.yaml
  flange_from_tcp: ../../samples/calibration/flange_from_tcp.yaml
upload: {plugin: ftp, host: 127.0.0.1, enabled: false}
plugin_paths: []
