"""How one run's nodes are named and wired, ROS-free: `meteorot run` and
launch/meteorot.launch.py both build their processes from `run_plan`.

A run lives in one namespace NS (`/` by default). The statistics node is
`NS/statistics`; the streams are `NS/meteorot/...` (relative names, see
`topics`). One simulator is `NS/simulator`. With K > 1 shards, simulator k
is `NS/shard_<k>/simulator` -- its own node name, so its population_complete
marker and its log are its own, and the parameter file key `/**/simulator`
still matches it -- and its streams are remapped back into NS
(`meteorot/final_state:=NS/meteorot/final_state`, ...), where the one
statistics node subscribes; only shard 0 publishes /clock. With
`clock_in_namespace`, /clock is remapped to NS/clock for every node of the
run, so that two runs in two namespaces of one ROS domain keep their
simulation clocks apart too (`meteorot run --namespace` does it).

`check_shards` refuses what cannot be split: shards < 1 (nothing to
divide by) and more shards than meteoroids (simulators with nothing to do).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from meteorot_ros.ros import topics
from meteorot_ros.ros.parameters import ParameterError


@dataclass(frozen=True)
class NodePlan:
    """One node process of a run: where it lives and what it is given."""

    name: str                       # node name (simulator, statistics)
    namespace: str                  # absolute node namespace
    remappings: tuple = ()          # ((from, to), ...) topic remappings
    parameters: dict = field(default_factory=dict)      # overrides of the parameter file
    label: str = ""                 # process label (log file name)

    def ros_arguments(self) -> list:
        """The `--ros-args` part of the command line of this node (after the flag)."""
        args = []
        if self.namespace != "/":
            args += ["-r", f"__ns:={self.namespace}"]
        for source, target in self.remappings:
            args += ["-r", f"{source}:={target}"]
        for name, value in self.parameters.items():
            text = ("true" if value else "false") if isinstance(value, bool) else str(value)
            args += ["-p", f"{name}:={text}"]
        return args


def check_shards(count: int, shards: int) -> None:
    """ValueError (one line) unless `count` meteoroids split over `shards` simulators."""
    if isinstance(shards, bool) or not isinstance(shards, int) or shards < 1:
        raise ParameterError(f"shards must be an integer >= 1 (one simulator per shard), "
                         f"got {shards!r}")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ParameterError(f"count must be an integer >= 1 (meteoroids in the population), "
                         f"got {count!r}")
    if shards > count:
        raise ParameterError(f"shards {shards} > count {count}: {shards - count} simulator(s) "
                         f"would have no meteoroid to integrate (use at most {count} "
                         f"shards, or more meteoroids)")


def shard_ranges(first: int, count: int, shards: int) -> list:
    """[(first_index, count)] of `shards` contiguous, disjoint, non-empty index ranges."""
    check_shards(count, shards)
    base, extra = divmod(count, shards)
    out, start = [], first
    for k in range(shards):
        n = base + (1 if k < extra else 0)
        out.append((start, n))
        start += n
    return out


def run_plan(count: int, shards: int = 1, *, first_index: int = 0, namespace: str = "/",
             clock_in_namespace: bool = False) -> list:
    """[NodePlan] of a run: the statistics node first, then the simulators."""
    ns = topics.normalize_namespace(namespace)
    ranges = shard_ranges(first_index, count, shards)
    clock = (((topics.TOPIC_CLOCK, topics.resolve("clock", ns)),)
             if clock_in_namespace and ns != "/" else ())
    plans = [NodePlan("statistics", ns, clock, {"shards": shards}, "statistics")]
    into_run = tuple((t, topics.resolve(t, ns)) for t in topics.NAMESPACED_SIMULATOR_TOPICS)
    for k, (first, n) in enumerate(ranges):
        overrides = {"first_index": first, "count": n}
        if shards == 1:
            plans.append(NodePlan("simulator", ns, clock, overrides, "simulator"))
            continue
        if k > 0:
            overrides["publish_clock"] = False          # one /clock per run
        plans.append(NodePlan("simulator", topics.resolve(f"shard_{k}", ns),
                              into_run + clock, overrides, f"simulator_shard_{k}"))
    return plans
