# The traction-loss scenario: the paper's network with a friction-0.1 strip along the inner side of the elbow and
# the U-bend (networks/paper_low_friction.yaml), 3-OOD, 120 rpm input, mu = 0 deg, so track A runs on the strip
# through both bends. The sweep runs it with every drivetrain (--drivetrain) to compare how each copes when one
# track loses traction. A robot that stops advancing fails the run as stalled; its bag is still analysed.
scenario:
  name: low_friction_mu0
  description: Paper network with a low-friction strip on the inner side of the bends, 3-OOD, 120 rpm, mu = 0 deg
  network: networks/paper_low_friction.yaml
  robot: robot.yaml
  orientation_deg: 0.0
  drivetrain: ood3
  design_orientation_deg: 0.0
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
    max_sim_time: 120.0         # s: more than the paper's 60 s, slip may slow the robot down
    stall_time: 5.0
    stall_distance: 0.005
  storage: mcap
