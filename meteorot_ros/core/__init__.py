"""ROS-free physics core of meteorot_ros (never imports rclpy)."""
