"""Load a rendered launch file with the REAL ros2/launch and ros2/launch_ros Python code.

Not a pytest test (no ROS 2 can be installed here): run by hand, once per change to the
launch template, with work trees of ros2/launch, ros2/launch_ros and ament/ament_index
checked out OUTSIDE the project (their code is never copied or committed here):

    python tests/ros2_offline/verify_launch.py SHIM_DIR FILE.launch.py
    PYTHONPATH=SHIM_DIR:LAUNCH/launch:LAUNCH_ROS/launch_ros:AMENT_INDEX/ament_index_python \
        python tests/ros2_offline/verify_launch.py --load FILE.launch.py

The first form writes SHIM_DIR: rclpy is a C extension, so its two validators that
``Node()`` imports are replaced by regex checks, and the message packages launch_ros
imports at module level (lifecycle_msgs, composition_interfaces) by placeholders that
``Node()`` never touches. Everything that builds and normalizes the launch description is
the real code.
"""

import sys
from pathlib import Path

PLACEHOLDER = '''class _Meta(type):
    def __getattr__(cls, name):
        return 0
def __getattr__(name):
    return _Meta(name, (), {})
'''
VALIDATORS = {
    "validate_namespace.py": "import re\ndef validate_namespace(ns):\n"
    "    if not re.match(r'^(/|(/[A-Za-z_][A-Za-z0-9_]*)+)$', ns):\n"
    "        raise ValueError(ns)\n    return True\n",
    "validate_node_name.py": "import re\ndef validate_node_name(name):\n"
    "    if not re.match(r'^[A-Za-z_][A-Za-z0-9_]*$', name):\n"
    "        raise ValueError(name)\n    return True\n",
}


def write_shims(folder: Path) -> None:
    rclpy = folder / "rclpy"
    rclpy.mkdir(parents=True, exist_ok=True)
    (rclpy / "__init__.py").write_text("", encoding="utf-8")
    for name, text in VALIDATORS.items():
        (rclpy / name).write_text(text, encoding="utf-8")
    for module in ("parameter", "executors", "logging"):
        (rclpy / f"{module}.py").write_text(PLACEHOLDER, encoding="utf-8")
    for package, modules in (("lifecycle_msgs", ("msg", "srv")),
                             ("composition_interfaces", ("srv",))):
        (folder / package).mkdir(exist_ok=True)
        for module in ("__init__", *modules):
            (folder / package / f"{module}.py").write_text(PLACEHOLDER, encoding="utf-8")


def load(path: str) -> None:
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument, ExecuteProcess
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from launch.utilities import perform_substitutions
    from launch_ros.actions import Node
    from launch_ros.utilities import evaluate_parameters

    context = LaunchContext()
    context.launch_configurations["plan"] = "/tmp/plan.json"
    description = PythonLaunchDescriptionSource(path).get_launch_description(context)
    print("LaunchDescription with", len(description.entities), "entities")
    for e in description.entities:
        if isinstance(e, DeclareLaunchArgument):
            print("  DeclareLaunchArgument", e.name)
        elif isinstance(e, Node):
            params = evaluate_parameters(context, e._Node__parameters)
            kinds = sorted({type(v).__name__ for p in params for v in p.values()})
            remaps = [(r[0][0].text, r[1][0].text) for r in e._Node__remappings]
            print("  Node", e.node_package, e.node_executable, "parameters",
                  sum(len(p) for p in params), kinds, "remappings", remaps)
        elif isinstance(e, ExecuteProcess):
            print("  ExecuteProcess", [perform_substitutions(context, part) for part in e.cmd])


if __name__ == "__main__":
    if sys.argv[1] == "--load":
        load(sys.argv[2])
    else:
        write_shims(Path(sys.argv[1]))
