"""The ROS 2 layer: rclpy lives here and nowhere else.

The simulator and statistics nodes, how a process runs nodes (`runtime`:
rclpy init, stop signals, spinning, worker threads), the one place where
core objects become messages and back (`conversions`), a bag's final states
decoded like the live node (`bag_states`), QoS profiles (`qos`), keeping DDS
on this host (`dds`), bag replay onto the graph (`replay`) and the 3-D bag
view (`bag_view`). A node module is never imported for helpers: only for its
node class, parameters and main().

May import: every other sub-package of meteorot_ros, rclpy and the ROS
message packages. Nothing outside `meteorot_ros.ros` and `meteorot_ros.cli`
imports it.
"""
