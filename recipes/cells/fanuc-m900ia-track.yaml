gluekit: 1
name: fanuc-m900ia-track
# FANUC M-900iA/260L of fanuc-m900ia.yaml on a 1.2 m integrated rail along the world x
# axis (a panel longer than one arm's reach). Stop-and-seal: each seam is sealed in the
# fewest stretches, each with the rail standing where the reach check's joint margins
# are best; every P[] carries the rail position as E1.
robot:
  model: fanuc_m900ia_260l      # FANUC M-900iA/260L (the paper's cell)
  urdf: null
  world_from_base: null         # the base at the rail's zero_mm reading
  track:
    axis: [1, 0, 0]             # the base moves along world +x as E1 grows
    range_mm: [0, 1200]         # E1 travel limits (controller reading)
    max_speed_mm_s: 1000
    zero_mm: 500                # at E1 = 500 mm the base stands at world_from_base
    coordinated: true           # integrated rail: P[] in world coordinates with E1
    motion: stops               # stop-and-seal; continuous: the rail moves with the arm
    overlap_mm: 20              # bead overlap where two stretches join
    external_axis: 1            # E1
    plan_step_mm: 200           # rail positions tried by the plan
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
  # CONFIG of every P[] comes from the joint solution the reach check verifies;
  # turn numbers are listed for these joints ($SCR_GRP[1].$TURN_AXIS on the controller)
  turn_axes: [4, 5, 6]
  max_lines: 9999               # longer programs are split into called sub-programs
  max_name_chars: 36            # set 8 for R-J3iB controllers
  # Flow command: AO[1] set per bead segment from the programmed speed (plain TP, no
  # option), volts = flow_offset_v + flow_volts_per_ml_s * F, F = pi r^2 V / 1000.
  # Flow that follows the *actual* TCP speed through CNT blends needs the controller's
  # TCP-speed analog output function (FANUC dispense application software, an option
  # set up on the controller); with it, drop flow_ao here.
  flow_ao: 1
  flow_volts_per_ml_s: 2.0      # dispenser flow command, V per ml/s
  flow_offset_v: 0.0
  ao_counts_per_v: 204.7        # AO value per volt of the cell's analog module: check it
calibration:
  robot_from_tracker: ../../samples/calibration/robot_from_tracker.yaml
  flange_from_tcp: ../../samples/calibration/flange_from_tcp.yaml
upload: {plugin: ftp, host: 127.0.0.1, enabled: false}
plugin_paths: []
