"""Thin rclpy layer: nodes and message conversions around the core."""
