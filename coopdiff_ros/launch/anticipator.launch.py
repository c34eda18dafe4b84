"""The anticipator node, optionally fed by a replayed bag.

    ros2 launch coopdiff_ros anticipator.launch.py
    ros2 launch coopdiff_ros anticipator.launch.py num_samples:=4 namespace:=robot1
    ros2 launch coopdiff_ros anticipator.launch.py bag:=bags/synthetic/test/synth_s1_0001_cylinder_carry

Parameters come from config/anticipator.yaml (or params_file:=...); each
parameter of coopdiff_ros.parameters is also a launch argument which, when
given, overrides the file. With bag:=, the
bag is replayed with /clock and the node runs on the bag's time (use_sim_time).
"""

from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from coopdiff_ros.parameters import PARAMETERS


def as_type(kind: type, name: str, text: str):
    if kind is bool:
        if text.lower() not in ("true", "false"):
            raise ValueError(f"launch argument {name}: expected true or false, got '{text}'")
        return text.lower() == "true"
    try:
        return kind(text)
    except ValueError:
        raise ValueError(f"launch argument {name}: expected {kind.__name__}, got '{text}'") from None


def nodes(context):
    arg = lambda name: LaunchConfiguration(name).perform(context)  # noqa: E731
    overrides = {p.name: as_type(type(p.default), p.name, arg(p.name)) for p in PARAMETERS if arg(p.name) != ""}
    bag = arg("bag")
    use_sim_time = bool(bag) or as_type(bool, "use_sim_time", arg("use_sim_time"))
    namespace = arg("namespace")
    actions = [Node(package="coopdiff_ros", executable="anticipator", name="anticipator", namespace=namespace,
                    output="screen", emulate_tty=True,
                    parameters=[arg("params_file"), {**overrides, "use_sim_time": use_sim_time}])]
    if bag:
        actions.append(Node(package="coopdiff_ros", executable="replay", name="coopdiff_replay", namespace=namespace,
                            output="screen", arguments=[bag, "--clock", "--rate", arg("bag_rate"),
                                                        *(["--loop"] if as_type(bool, "bag_loop", arg("bag_loop")) else [])]))
    return actions


def parameter_arguments() -> list[DeclareLaunchArgument]:
    """One argument per node parameter, empty by default (the parameter file's value stands)."""
    return [DeclareLaunchArgument(p.name, default_value="", description=f"{p.description} (empty: the parameter "
                                  "file's)") for p in PARAMETERS]


def generate_launch_description() -> LaunchDescription:
    config = Path(get_package_share_directory("coopdiff_ros")) / "config" / "anticipator.yaml"
    return LaunchDescription([
        DeclareLaunchArgument("params_file", default_value=str(config), description="node parameter file"),
        DeclareLaunchArgument("namespace", default_value="", description="namespace of the node and its topics"),
        DeclareLaunchArgument("bag", default_value="", description="bag folder to replay (with /clock)"),
        DeclareLaunchArgument("bag_rate", default_value="1.0", description="replay speed factor"),
        DeclareLaunchArgument("bag_loop", default_value="false", description="replay the bag again and again"),
        DeclareLaunchArgument("use_sim_time", default_value="false", description="run on /clock (true with bag:=)"),
        *parameter_arguments(),
        OpaqueFunction(function=nodes),
    ])
