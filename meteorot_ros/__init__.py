"""meteorot_ros: rotation of cometary meteoroids after gas-drag ejection.

`meteorot_ros.core` is the ROS-free physics core; `meteorot_ros.ros` holds
the rclpy nodes that stream its results.
"""

__version__ = "0.1.0"
