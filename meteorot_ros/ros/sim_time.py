"""The simulation-time epoch of every stamp, ROS-free (docs/reference/ros-interface.md).

ROS reads a stamp of exactly 0 as "unset" (tf2, RViz and message_filters
drop or warn about it), so simulation time does not start at 0: the first
meteoroid of a simulator is released at `SIM_EPOCH_NS` (1 s), and every
stamp and /clock value is

    stamp = SIM_EPOCH + offset + t

with `offset` the summed flight times of the simulator's earlier meteoroids
and `t` the time since this meteoroid's release. The simulator, the
statistics node (the static transform of the bag) and the tests use this one
constant; replay and bag-diff only ever copy or compare recorded stamps.
"""

SIM_EPOCH_NS = 1_000_000_000          # sim time of the first release [ns]
SIM_EPOCH_S = SIM_EPOCH_NS * 1e-9     # the same in seconds (exactly 1.0)

assert SIM_EPOCH_S * 1e9 == SIM_EPOCH_NS
