# The paper's experiment (3-OOD, 120 rpm from t = 0) over 3 mm weld beads at every joint of a straight and a bend,
# mu = 0 deg.
scenario:
  name: weld_bead_mu0
  description: Paper network with 3 mm weld beads at every joint of a straight and a bend, 3-OOD, 120 rpm, mu = 0 deg
  network: networks/paper_weld_beads.yaml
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
    max_sim_time: 90.0
    stall_time: 5.0
    stall_distance: 0.005
  storage: mcap
