"""The comet's heliocentric state from a host: the simulator's meteorot/comet_state input.

With `comet_state_source: topic` a host publishes where its comet is, as a
nav_msgs/Odometry on `meteorot/comet_state`: header.frame_id a heliocentric
inertial frame (the Sun at its origin), pose.pose.position the comet centre
[m], twist.twist.linear its velocity [m s^-1] in child_frame_id (REP-105; a
child frame whose orientation is the identity, or none, gives the velocity in
the heliocentric frame itself). Each meteoroid's integration starts from the
latest state (`population.heliocentric`); until the first arrives no
meteoroid is integrated, so none is released: the node says so once in its
log and counts the releases held on /diagnostics.
"""

from __future__ import annotations

import threading

from meteorot_ros.population.heliocentric import HeliocentricState
from meteorot_ros.ros import conversions as conv
from meteorot_ros.ros import qos as qos_mod

__all__ = ["CometStateInput", "heliocentric_state"]

WAIT_POLL_S = 0.05


def heliocentric_state(msg) -> HeliocentricState:
    """The HeliocentricState of a comet_state Odometry (ValueError for a state
    that cannot be: not finite, at the Sun)."""
    p, q, v = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
    velocity = (v.x, v.y, v.z)
    if (q.x, q.y, q.z, q.w) != (0.0, 0.0, 0.0, 0.0):       # an unset orientation: identity
        velocity = tuple(conv.rotate((q.x, q.y, q.z, q.w), velocity))
    return HeliocentricState(position=(p.x, p.y, p.z), velocity=velocity)


class CometStateInput:
    """The latest comet state a host published, for the simulator's integrations."""

    def __init__(self, node, topic: str = conv.TOPIC_COMET_STATE, on_state=None):
        self._node = node
        self._on_state_callback = on_state
        self._lock = threading.Lock()
        self.latest: HeliocentricState | None = None
        self.frame_id = ""
        self.received = 0
        self.refused = 0
        self.releases_held = 0
        self._held_stamp = None
        self._waiting_logged = False
        self.subscription = node.create_subscription(
            conv.Odometry, topic, self._on_state, qos_mod.comet_state_qos())

    def _on_state(self, msg) -> None:
        try:
            state = heliocentric_state(msg)
        except ValueError as exc:
            with self._lock:
                self.refused += 1
            self._node.get_logger().error(f"comet state refused: {exc}")
            return
        with self._lock:
            self.latest, self.frame_id = state, msg.header.frame_id
            self.received += 1
        if self._on_state_callback is not None:
            self._on_state_callback(msg)

    def wait_for_state(self, stop: threading.Event) -> HeliocentricState:
        """The latest state; waits for the first (InterruptedError once `stop` is set)."""
        while not stop.is_set():
            with self._lock:
                state = self.latest
            if state is not None:
                return state
            if not self._waiting_logged:
                self._waiting_logged = True
                self._node.get_logger().warning(
                    f"no comet state on {self.subscription.topic_name} yet "
                    f"(comet_state_source topic): no meteoroid is released until one arrives")
            stop.wait(WAIT_POLL_S)
        raise InterruptedError("stopped while waiting for a comet state")

    def hold(self, release_stamp_ns) -> None:
        """Count a release that is due while no comet state has arrived (once per stamp)."""
        with self._lock:
            if self.latest is None and release_stamp_ns != self._held_stamp:
                self._held_stamp = release_stamp_ns
                self.releases_held += 1

    def diagnostics(self) -> dict:
        with self._lock:
            return {"comet_state": "none yet" if self.latest is None else
                    f"{self.latest.r_au:.6g} AU in {self.frame_id or '?'}",
                    "comet_states_received": self.received,
                    "releases_held_for_comet_state": self.releases_held}

    def destroy(self) -> None:
        self._node.destroy_subscription(self.subscription)
