# Parameters of `ros2 run mpc3_differential differential_node` (node name mpc3_differential).
# The paper's 3-OOD: worm k = 20, output ratio j = 2, input held at 120 rpm (12.566 rad/s, sent on
# /mpc3/motor/command), so 12 rpm = 50.27 mm/s at the tracks under equal loads. Units SI (REP 103).
mpc3_differential:
  ros__parameters:
    use_sim_time: true
    drivetrain: ood3                  # ood3 | rigid | mrinspect | predefined (read-only at run time)
    k: 20.0                           # input shaft / 2-OD ring gears R1..R3 (worm)
    j: 2.0                            # outputs O1..O3 turn j times the 2-ID ring gears R4..R6
    side_gear_inertia: 5.0e-7         # kg m^2, each side gear S1..S12 (20 mm, 10 g bevel gear)
    ring_inertia: 0.0                 # kg m^2, each ring gear R1..R6 (neglected, as in the paper)
    output_inertia: 0.0               # kg m^2, each output gear (the track's own inertia is in the sim)
    input_inertia: 0.0                # kg m^2, motor rotor + worm (neglected)
    motor_torque_limit: 0.25          # N m at the input shaft (2.5 N m at the tracks through k/j)
    max_speed: 20.0                   # rad/s, |setpoint| limit
    max_acceleration: 60.0            # rad/s^2: 0 -> 120 rpm in 0.21 s
    # Gains for the 30 Hz torque exchange of config/params/sim.yaml (the servo is sampled at that rate). The
    # input sees J of about 8e-5 kg m^2 (robot and tracks through j/k); with the sample time T = 1/30 s,
    # kp T / J = 1.0 and ki T^2 / J = 1.4, inside the discrete PI's stability region: ki 0.2-0.3 oscillated
    # (100 mm/s step to step), kp 0.0072 did already at 120 Hz. A PI lags a ramp load by (d tau/dt) / ki:
    # +0.6 % on the mean track speed in the elbow, where gravity's share of the load falls. The leaky second
    # integrator cuts that lag to (d tau/dt) / (ki + kii T_a) = 1/7 of it: kii = 0.3 is a tenth of the
    # stability bound kp ki / J = 3.0, T_a = 2 s forgets a start or a stall. docs/sim_physics.md,
    # "Control rate and servo".
    servo_kp: 0.0024                  # N m s/rad
    servo_ki: 0.1                     # N m/rad
    servo_kii: 0.3                    # N m/(rad s)
    servo_angle_time: 2.0             # s
    acceleration_filter_time_constant: 0.01   # s
    # rigid: the couplings act through the 30 Hz exchange, so K dt^2 / J and C dt / J (J = 1.5e-3 kg m^2, a
    # slipping track) must stay below about 1: 10 N m/rad and 0.2 N m s/rad oscillated and threw the robot out
    rigid_stiffness: 1.0              # N m/rad, rigid drivetrain track-to-shaft coupling
    rigid_damping: 0.02               # N m s/rad
    track_radius: 0.04                # m, D_s / 2 = 80 mm / 2
    design_orientation_deg: 0.0       # predefined: bend speeds computed for this orientation
    network_config: networks/paper.yaml
    command_timeout: 2.0              # s (wall clock) without a command -> hold zero speed; 0 = never
    executor: events                  # events (C++ EventsExecutor) | single_threaded
    state_publish_divider: 2          # publish /mpc3/motor/state and gear_speeds every Nth step
