"""`ros2 launch mpc3_bringup paper.launch.py mu:=30 drivetrain:=ood3 network:=networks/paper.yaml namespace:=`

The three nodes of a paper run, each with its shipped params file: the monitor (records the bag), the
differential and the sim. Each fact is set once, on the node that owns it: the orientation and the network on the
sim, the drivetrain on the differential. Drive the motor with
`ros2 topic pub --rate 10 /mpc3/motor/command std_msgs/msg/Float64 "{data: 12.566370614359172}"`.

Needs a full ROS 2 install (`ros2 launch` is not among the PyPI wheels); the module-level NODES table is what a
unit test checks against the built workspace.
"""

# (package, executable, params file under share/mpc3_common/config/params,
#  (parameter, launch argument, type) set on this node)
NODES = (
    ("mpc3_monitor", "monitor_node", "monitor.yaml", ()),
    ("mpc3_differential", "differential_node", "differential.yaml", (("drivetrain", "drivetrain", str),)),
    ("mpc3_sim", "sim_node", "sim.yaml", (("orientation_deg", "mu", float), ("network_config", "network", str))),
)
ARGUMENTS = (
    ("mu", "0.0", "insertion orientation mu (deg), set on the sim"),
    ("drivetrain", "ood3", "ood3 | rigid | mrinspect | predefined, set on the differential"),
    ("network", "networks/paper.yaml", "pipe network file, set on the sim"),
    ("namespace", "", "namespace of the whole suite (two suites side by side: two namespaces)"),
)


def generate_launch_description():
    import os

    from ament_index_python.packages import get_package_share_directory
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node
    from launch_ros.parameter_descriptions import ParameterValue

    params = os.path.join(get_package_share_directory("mpc3_common"), "config", "params")
    actions = [DeclareLaunchArgument(name, default_value=default, description=text)
               for name, default, text in ARGUMENTS]
    for package, executable, params_file, overrides in NODES:
        actions.append(Node(
            package=package, executable=executable, namespace=LaunchConfiguration("namespace"), output="screen",
            parameters=[os.path.join(params, params_file),
                        {param: ParameterValue(LaunchConfiguration(arg), value_type=kind)
                         for param, arg, kind in overrides}]))
    return LaunchDescription(actions)
