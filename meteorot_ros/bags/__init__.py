"""Bags: rosbag2-compatible MCAP files, written and read without ROS.

One idea per module, imported from the module itself (nothing is
re-exported here):

    message_definitions  ROS 2 message definitions, CDR layout, type hashes
    conventions          rosbag2's constants (version, profile, file names)
    errors               BagError, IncompleteBagError, BagWriteError, BagClosedError
    records              BagMessage, TopicInfo, BagInfo
    qos                  offered QoS profiles as rosbag2 YAML
    metadata             metadata.yaml: build, write atomically, read
    mcap_file            one rosbag2-profile MCAP file being written
    writer               BagWriter
    signals              install_signal_close (close on SIGINT/SIGTERM)
    scan                 reading one MCAP file, complete or cut short
    integrity            check_bag: is a bag whole (footer, metadata.yaml, counts)?
    reader               read_bag, bag_info, bag_topics, mcap_files (refuse
                         incomplete bags unless allow_incomplete=True)
    repair               repair_bag (a bag whose recorder died)

May import: the standard library, mcap, pyyaml. Never another sub-package
of meteorot_ros, and never rclpy: a bag can be read where ROS is not installed.
"""
