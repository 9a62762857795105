"""The plan's ROS 2 edges: parameters (the launch rule), URDF, launch and params files.

Everything here reads only the plan and produces data in a real ROS 2 format; the facts
these modules follow are in docs/ros2.md.
"""
