# Parameters of `ros2 run mpc3_sim sim_node` (node name mpc3_sim). Units SI (REP 103); see README.md, "The simulator node".
# The sim is the clock source: it publishes /clock from its step count and never runs on sim time itself.
mpc3_sim:
  ros__parameters:
    use_sim_time: false
    robot_config: robot.yaml              # relative: the cwd, then share/mpc3_sim/config (read-only at run time)
    network_config: networks/paper.yaml   # (read-only at run time)
    orientation_deg: 0.0                  # deg, [0, 360): track A's angle about the axis from the start normal
    mode: lockstep                        # lockstep | realtime (read-only at run time)
    physics_rate_hz: 240.0                # Hz, physics step 1/rate (read-only at run time)
    control_rate_hz: 30.0                 # Hz, /clock + /joint_states + torque replies; divides physics_rate_hz
    solver_iterations: 80                 # PyBullet solver iterations (read-only at run time)
    solver_residual_threshold: 1.0e-6     # the solver stops early below this residual (read-only)
    contact_processing_threshold: 3.0e-5  # m: speculative contacts farther out are not solved (read-only)
    real_time_factor: 1.0                 # realtime mode: sim s per wall s (changeable)
    torque_timeout: 0.25                  # s wall: lockstep wait per step / realtime torque age, then limp
    state_publish_rate_hz: 30.0           # Hz sim time: /odom, contacts, /mpc3/progress (read-only at run time)
    marker_rate_hz: 10.0                  # Hz sim time: /mpc3/robot_markers, 0 = off (changeable)
    max_track_torque: 5.0                 # N m, commanded torques clamped to +-this (changeable)
    stop_at_end: false                    # exit 0 once the body has left the far end
    start_paused: false                   # start paused; ~/resume runs
    executor: events                      # events (C++ EventsExecutor) | single_threaded (read-only at run time)
