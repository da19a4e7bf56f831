gluekit: 1
name: abb-irb6700
robot:
  model: abb_irb6700_200_260    # no built-in model yet: give urdf: for the reach check
  urdf: null
  world_from_base: null
post:
  plugin: abb_rapid
  tool_name: tGun               # PERS tooldata from the calibrated flange_from_tcp
  tool_mass_kg: 12.0
  tool_cog_mm: [0.0, 0.0, 120.0]
  wobj_name: wPanel
  user_frame: null              # wobj uframe as x,y,z,q1,q2,q3,q4 when not the world frame
  gun_do: doGun
  ready_request_do: doSealReq
  ready_di: diSealRdy
  zone: z1
  air_speed: v500
calibration:
  robot_from_tracker: ../../samples/calibration/robot_from_tracker.yaml
  flange_from_tcp: ../../samples/calibration/flange_from_tcp.yaml
upload: null
plugin_paths: []
