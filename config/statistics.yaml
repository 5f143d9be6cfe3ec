# ROS 2 parameter file of the `statistics` node (meteorot_ros).
#   ros2 run meteorot_ros statistics --ros-args --params-file config/statistics.yaml
/**/statistics:
  ros__parameters:
    bag_path: ""                  # bag folder to record (must not exist); "": no bag
    summary_file: ""              # JSON of the final summary; "": none
    shards: 1                     # simulators that together make the population
    summary_period: 2.0           # [s] between summaries while results arrive
    drain_timeout: 10.0           # [s] to wait for trajectory messages in flight at the end
    n_bootstrap: 1000             # bootstrap resamples (statistical errors)
    bootstrap_seed: 0
    exit_when_complete: true
    parent_frame: world           # the comet frame's parent on the bag's /tf_static
    topics: [meteorot/final_state, meteorot/inertia, meteorot/odometry,
            meteorot/wrench, meteorot/marker, /clock]
    # (add meteorot/comet_state where a host publishes it: the bag's comet frame)
    host_topics: []               # a host's own topics to record too, e.g. [/spacecraft/odometry]
    host_topic_types: []          # their types, in order, e.g. [nav_msgs/msg/Odometry]
    autostart: true               # configure + activate at start (false: wait for a manager)
