"""Transports behind the runtime's ports. dds.py: Cyclone DDS, ROS 2 wire-compatible."""
