"""The names of the ROS interface's topics (docs/ros-interface.md), ROS-free.

`conversions` maps them to their message types; `parameters` needs them
(the statistics node's `topics` parameter) in a process that never imports
rclpy nor a message package (the `meteorot run` parent).
"""

TOPIC_FINAL_STATE = "/meteorot/final_state"
TOPIC_ODOMETRY = "/meteorot/odometry"
TOPIC_WRENCH = "/meteorot/wrench"
TOPIC_INERTIA = "/meteorot/inertia"
TOPIC_MARKER = "/meteorot/marker"
TOPIC_SUMMARY = "/meteorot/summary"
TOPIC_CLOCK = "/clock"

# every topic of the interface
TOPICS = (TOPIC_FINAL_STATE, TOPIC_ODOMETRY, TOPIC_WRENCH, TOPIC_INERTIA, TOPIC_MARKER,
          TOPIC_CLOCK, TOPIC_SUMMARY)
# the simulator's streams, which the statistics node records
SIMULATOR_TOPICS = (TOPIC_FINAL_STATE, TOPIC_INERTIA, TOPIC_ODOMETRY, TOPIC_WRENCH,
                    TOPIC_MARKER, TOPIC_CLOCK)

# KEEP_LAST depth of the trajectory streams (the simulator's `trajectory_depth`)
TRAJECTORY_DEPTH = 1000

# TF: absolute, as tf2 has them (every TF listener reads /tf and /tf_static);
# the statistics node writes both into the bag itself, from the Odometry poses
# (bags.transforms), and the simulator publishes them live where tf2_msgs exists
TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"
