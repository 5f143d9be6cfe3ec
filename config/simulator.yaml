# ROS 2 parameter file of the `simulator` node (meteorot_ros).
#   ros2 run meteorot_ros simulator --ros-args --params-file config/simulator.yaml
#   meteorot run --config config/simulator.yaml
# The key `/**/simulator` is the node name `simulator` in any namespace, so
# shards started in their own namespaces (/shard_0/simulator, ...) read it too.
# Every parameter is declared with a descriptor (ranges; read-only unless
# noted) and validated at start-up: a bad value is refused, naming it.
/**/simulator:
  ros__parameters:
    # configuration (physics spec sections 2-5)
    gas_model: M2002-050          # M2002-050 | M2002-002 | J1995-100
    interaction: diffuse          # diffuse | specular
    size: 0.01                    # D, equal-volume diameter [m]
    density: 1600.0               # [kg m^-3]
    shadowing: true
    release_measure: time         # time | true_anomaly (uniform in time / in true anomaly)
    comet: encke                  # encke | encke_small_nucleus | tempel_tuttle (config/*.yaml)
    comet_radius: 0.0             # Rc [m] (0: the preset's), likewise:
    comet_mass: 0.0               # Mc [kg]
    perihelion_au: 0.0            # q [AU]
    semi_major_axis_au: 0.0       # a [AU]
    comet_state_source: orbit     # orbit | topic (a host's heliocentric meteorot/comet_state)
    publish_comet_frame: true     # false: the host publishes <parent_frame> -> comet
    shape_sets: [clay, fragments, gravel]
    shapes_directory: ""          # "": the package's shapes/
    shape: ""                     # one mesh for every meteoroid instead of the sets
    # population: meteoroid i derives from (seed, i); shards take disjoint
    # [first_index, first_index + count) ranges of the same seed
    count: 100
    first_index: 0
    configuration: 0              # campaign configuration index c (ids c * 10^7 + i)
    seed: 1
    # streams (docs/reference/ros-interface.md)
    sample_interval: 60.0         # sim seconds between trajectory samples (0: none)
    markers: true                 # meshes once per flight in their own frames, the nucleus
    mesh_display_scale: 1.0       # meshes drawn at this multiple of their true size
    marker_triangles: 200         # facets of the decimated marker mesh
    max_publish_rate: 2000.0      # trajectory messages per wall second (may change at run time)
    trajectory_depth: 1000        # KEEP_LAST depth of the trajectory streams
    publish_clock: true
    parent_frame: world           # the comet frame's parent on /tf_static (live, with tf2_msgs)
    # execution
    workers: 2                    # integrator processes (spawned, never forked)
    wait_for_subscribers: 1       # final-state subscribers to wait for (0: none)
    subscriber_timeout: 60.0      # [s]
    ack_timeout: 60.0             # [s] for every subscriber to acknowledge at the end
    method: splitting             # integrator: splitting (kernel 4's default) or dop853
    rtol: 0.0                     # DOP853 relative tolerance (0: integrator default)
    max_time: 0.0                 # flight time limit [s] (0: integrator default)
    max_steps: 0                  # step limit (0: integrator default)
    exit_when_done: true
    # co-simulation (docs/reference/ros-interface.md, "Co-simulation")
    autostart: true               # configure + activate at start (false: wait for a manager)
    clock_mode: batch             # batch | paced | follow (follow needs use_sim_time: true)
    clock_rate: 50.0              # paced: /clock messages per wall second
    real_time_factor: 1.0         # paced: sim seconds per wall second (may change at run time)
    lookahead: -1.0               # paced/follow: publish at most this far ahead [s] (-1: follow one sample_interval, paced 0)
    release_rate: 0.0             # releases per sim second, Poisson (0: one after another)
    max_in_flight: 100000         # most meteoroids in flight at once
    diagnostics_period: 1.0       # [s] of wall time between /diagnostics (0: none)
