"""The plan's ROS 2 edges: parameters (the launch rule), URDF, launch and params files.

Everything here reads only the plan and produces data in a real ROS 2 format; the facts
these modules follow are in docs/ros2.md.
"""

from __future__ import annotations


class Ros2RenderError(ValueError):
    """The plan has no faithful rendering in a ROS 2 format; ``code`` is a diagnostic code."""

    def __init__(self, code: str, message: str, hint: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message
        self.hint = hint
