"""meteorot_ros: rotation of cometary meteoroids after gas-drag ejection.

The sub-packages are the architecture, each importing only those before it:

    physics        one ejection: body, gas, drag, dynamics, spin, final state
    shape_library  the meteoroid shapes on disk, their generator and manifest
    population     release points, campaigns, statistics, plots, reports
    bags           rosbag2-compatible MCAP bags, written and read without ROS
    ros            rclpy nodes and message conversions (rclpy lives only here)
    cli            the `meteorot` command

`resources` says where the data folders are; `benchmark` times the physics.
"""

__version__ = "0.1.0"
