# Parameters of the monitor node (`ros2 run mpc3_monitor monitor_node --ros-args --params-file this`).
# Units: SI; *_hz in Hz of sim time; *_period, *_interval, *_timeout in wall seconds; stall_time and
# contact_loss_debounce in sim seconds. See README.md, "Monitor node".
mpc3_monitor:
  ros__parameters:
    use_sim_time: true
    network_config: networks/paper.yaml
    metrics_rate_hz: 20.0
    slip_warn_threshold: 0.05
    contact_min_force: 1.0
    contact_loss_debounce: 0.2
    stall_distance: 0.005
    stall_time: 2.0
    peer_timeout: 2.0
    diagnostics_period: 1.0
    record: true
    storage: mcap
    bag_path: ""
    runs_dir: runs
    flush_interval: 1.0
    discovery_period: 0.5
    history_depth: 0           # KEEP_ALL
    executor: events
    drain_timeout: 10.0
    scenario: manual
    robot_config: robot.yaml
    orientation_deg: 0.0
    drivetrain: ood3
