"""Bags: rosbag2-compatible MCAP files, written and read without ROS.

The ROS 2 message definitions, their CDR encoding and type hashes
(`message_definitions`) and the bag itself (`bag`): writer, reader,
metadata.yaml and recovery of a bag that was cut short.

May import: the standard library, mcap, pyyaml. Never another sub-package
of meteorot_ros, and never rclpy: a bag can be read where ROS is not installed.
"""
