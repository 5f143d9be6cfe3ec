"""The simulator's clock in each `clock_mode`: which stamps are due, and when.

batch has no clock (everything is due at once); paced runs its own
(`real_time_factor` x the wall time since activation, frozen while
inactive); follow reads the node clock, which follows the host's /clock.
"""

from __future__ import annotations

import math
import time

from meteorot_ros.ros.sim_time import SIM_EPOCH_NS


class SimClock:
    """The clock that decides which samples are due, in one of the three modes.

    Internal stamps (the `emitter.Schedule` axis) are published plus
    `shift_ns`: in follow mode the time the host clock ran while the node was
    inactive, so that the meteoroids in flight go on where they stopped.
    `now_ns()` is the clock on the internal axis (None: no clock yet; batch
    has none and publishes everything at once).
    """

    def __init__(self, node, mode: str, params: dict):
        self.node = node
        self.mode = mode
        self.shift_ns = 0
        self.rate = float(params["clock_rate"])
        self.factor = float(params["real_time_factor"])
        self.interval = float(params["sample_interval"])
        look = float(params["lookahead"])
        if look < 0.0:
            look = float(params["sample_interval"]) if mode == "follow" else 0.0
        self.lookahead_ns = int(round(look * 1e9))
        self._base_sim = SIM_EPOCH_NS            # paced: sim time at _base_wall
        self._base_wall = None
        self._next_tick = 0.0
        self._paused_host = None
        self._last_host = None

    # paced --------------------------------------------------------------------
    def set_factor(self, factor: float) -> None:
        if self.mode == "paced" and self._base_wall is not None:
            self._base_sim = self._paced_now()
            self._base_wall = time.monotonic()
        self.factor = float(factor)

    def _paced_now(self) -> int:
        return self._base_sim + int((time.monotonic() - self._base_wall) * self.factor * 1e9)

    def _host_now(self) -> int | None:
        ns = self.node.get_clock().now().nanoseconds
        return ns if ns > 0 else None

    def origin_ns(self) -> int | None:
        """Where the first release goes (None: wait for the host's first /clock)."""
        if self.mode == "follow":
            return self._host_now()
        return SIM_EPOCH_NS

    def resume(self) -> None:
        if self.mode == "paced":
            self._base_wall = time.monotonic()
            self._next_tick = self._base_wall
        elif self.mode == "follow" and self._paused_host is not None:
            now = self._host_now()
            if now is not None:
                self.shift_ns += max(0, now - self._paused_host)
            self._paused_host = None

    def pause(self) -> None:
        if self.mode == "paced" and self._base_wall is not None:
            self._base_sim = self._paced_now()
            self._base_wall = None
        elif self.mode == "follow":
            self._paused_host = self._host_now()

    def now_ns(self) -> int | None:
        if self.mode == "paced":
            return self._paced_now() if self._base_wall is not None else self._base_sim
        if self.mode == "follow":
            host = self._host_now()
            if host is None:
                return None
            if self._last_host is not None and host < self._last_host:
                self.node.get_logger().warning(
                    f"the host clock jumped back from {self._last_host * 1e-9:.3f} s to "
                    f"{host * 1e-9:.3f} s: output holds until it is there again (nothing is "
                    f"published twice or restamped)")
            self._last_host = host if self._last_host is None else max(self._last_host, host)
            return host - self.shift_ns
        return None

    def horizon_ns(self, now: int | None) -> float:
        if self.mode == "batch":
            return math.inf
        if now is None:
            return -math.inf
        if self.mode == "follow":                # never behind a jump back
            now = min(now, self._last_host - self.shift_ns)
        return now + self.lookahead_ns

    def late_after_ns(self) -> int:
        """How far the clock may be past a stamp when its sample goes out, on time.

        paced: one tick (the larger of one /clock period and one
        sample_interval): a sample is late once it misses its tick, i.e. the
        integrators or the publisher fell behind; the smaller delays of a
        loaded machine (scheduling) are reported apart, as the largest
        lateness. follow: nothing (samples go out up to `lookahead` before
        their stamp, and late once the host clock has passed it).
        """
        if self.mode != "paced":
            return 0
        return int(max(self.factor / self.rate, self.interval) * 1e9)

    def tick_due(self) -> bool:
        """paced: time for the next /clock message."""
        if self.mode != "paced" or self._base_wall is None:
            return False
        wall = time.monotonic()
        if wall < self._next_tick:
            return False
        self._next_tick = max(self._next_tick + 1.0 / self.rate, wall - 1.0 / self.rate)
        return True


