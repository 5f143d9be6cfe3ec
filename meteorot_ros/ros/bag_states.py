"""What a recorded bag says about its population, decoded like the live node.

The final states and population_complete markers of a bag
(`final_states_from_bag`) and the bootstrap setting of the recorder's last
summary (`recorded_bootstrap`): the bag's CDR bytes go through rclpy
deserialization and `conversions`, exactly as the statistics node decodes
them live, so `meteorot stats BAG` recomputes the live numbers.
"""

from __future__ import annotations

from rclpy.serialization import deserialize_message

from meteorot_ros.bags.reader import read_bag
from meteorot_ros.ros import conversions as conv


def final_states_from_bag(path, *, allow_incomplete: bool = False):
    """(final states, population_complete markers) recorded in a bag.

    A bag whose recorder died raises IncompleteBagError unless
    allow_incomplete: then it yields the final states of its complete chunks.
    """
    states, markers = {}, {}
    for record in read_bag(path, topics=[conv.TOPIC_FINAL_STATE],
                           allow_incomplete=allow_incomplete):
        msg = deserialize_message(record.data, conv.DiagnosticArray)
        if conv.is_population_complete(msg):
            done = conv.population_complete_from_msg(msg)
            markers[done.source] = done
        else:
            state = conv.final_state_from_msg(msg)
            states[state.meteoroid_id] = state
    return list(states.values()), markers


def recorded_bootstrap(bag, *, allow_incomplete: bool = False) -> int:
    """n_bootstrap of the last summary the recorder wrote into the bag (else 1000)."""
    n = 1000
    for record in read_bag(bag, topics=[conv.TOPIC_SUMMARY], allow_incomplete=allow_incomplete):
        summaries, _ = conv.summary_from_msg(deserialize_message(record.data,
                                                                 conv.DiagnosticArray))
        for values in summaries.values():
            if "n_bootstrap" in values:
                n = int(values["n_bootstrap"])
    return n
