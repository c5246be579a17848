# The paper's experiment (Kumar et al., MPC-III): the 3-OOD, input held at 120 rpm from t = 0, robot inserted at
# orientation mu = 0 deg, through vertical 550 mm, 90-degree elbow, horizontal 350 mm, U-bend, horizontal 150 mm.
scenario:
  name: paper_mu0
  description: Paper network, 3-OOD, constant 120 rpm input, mu = 0 deg
  network: networks/paper.yaml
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
    control_rate_hz: 30.0    # torques exchanged every 8 physics steps (docs/model.md, "Control rate")
  stop:
    at_end: true
    max_sim_time: 90.0
    stall_time: 5.0
    stall_distance: 0.005
  storage: mcap
