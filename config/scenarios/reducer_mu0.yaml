# The 3-OOD at 120 rpm from t = 0 through a concentric reducer on the level: the bore narrows by 8 mm over 150 mm
# (networks/reducer_level.yaml), mu = 0 deg.
scenario:
  name: reducer_mu0
  description: Level pipe with a concentric reducer (137.9 to 129.9 mm bore), 3-OOD, 120 rpm, mu = 0 deg
  network: networks/reducer_level.yaml
  robot: robot.yaml
  orientation_deg: 0.0
  drivetrain: ood3
  motor:
    kind: constant
    speed: 12.566370614359172   # rad/s = 120 rpm at the input shaft (12 rpm at the tracks)
    start_time: 0.0
  sim:
    mode: lockstep
    physics_rate_hz: 240.0
    control_rate_hz: 30.0
  stop:
    at_end: true
    max_sim_time: 60.0
    stall_time: 5.0
    stall_distance: 0.005
  storage: mcap
