"""The emitter's schedule: when each meteoroid is released, which samples are due.

ROS-free (numpy only), so that the schedule is tested without DDS. The
simulator node hands it each integrated meteoroid in index order
(`release`), and asks it for the samples whose stamps the clock has reached
(`due`); it never integrates anything itself.

The time axis is integer nanoseconds. A meteoroid released at R has its
sample at time t since release stamped R + t. Release times:

- `release_rate` 0: each meteoroid is released when the previous flight
  ends (as a batch run does): one meteoroid in flight at any stamp;
- `release_rate` r > 0: at seeded Poisson times (exponential gaps of mean
  1/r s, drawn from a generator of (seed, configuration, first_index) that is
  independent of the meteoroids' own draws, so that meteoroid i is still the
  meteoroid i of a batch run or a campaign, bit for bit);
- never before `earliest` (the clock's now, for a manager's `release_one`
  or a resumed emission), and never while `max_in_flight` flights are in
  flight: a release waits for the first of them to end.

With `aligned` (every mode but batch) releases fall on the tick grid
origin + k * sample_interval, and sample k of a flight belongs to the k-th
tick after its release (the tick at or before it): the node publishes each
tick as one swarm message of every meteoroid in flight there. The integrator takes sample k at the first
step past k * sample_interval (it never shortens a step for a sample, so a
sampled flight is the campaign's flight, bit for bit), so a sample's stamp
is its tick plus a fraction of one step; the swarm carries that offset per
point, as a lidar cloud carries each point's time. (A flight's last sample,
where it leaves the domain, belongs to no tick.)
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

NO_TICK = -1             # the tick of a sample that belongs to none (a flight's last)

# spawn-key tag of the release-time generator: the meteoroids' own draws use
# SeedSequence(seed, spawn_key=(configuration, index)), two entries
RELEASE_KEY = 0x52454C   # "REL"



@dataclass
class Flight:
    """One meteoroid in flight: its stamps and how far it has been published."""

    meteoroid_id: int
    index: int
    result: object                  # the node's MemberResult
    release_ns: int
    stamps: np.ndarray              # int64 ns, one per sample, non-decreasing
    end_ns: int                     # release_ns + flight time
    ticks: np.ndarray               # int64 per sample: the stamp of its tick (NO_TICK: none)
    next_sample: int = 0            # the first sample not yet published
    finished: bool = False          # its final state has been published
    marked: bool = False            # a Marker of it was published (delete it at the end)
    release: object = None          # the node's: its release rotation, computed once


@dataclass(order=True)
class _Event:
    stamp: int
    order: int
    flight: Flight = field(compare=False)


class Schedule:
    """Release times and the merged, stamp-ordered samples of all flights."""

    def __init__(self, *, sample_interval: float, release_rate: float, max_in_flight: int,
                 aligned: bool, origin_ns: int, seed: int, configuration: int,
                 first_index: int):
        if not (sample_interval >= 0.0 and math.isfinite(sample_interval)):
            raise ValueError(f"sample_interval must be >= 0, got {sample_interval!r}")
        if not (release_rate >= 0.0 and math.isfinite(release_rate)):
            raise ValueError(f"release_rate must be >= 0, got {release_rate!r}")
        if max_in_flight < 1:
            raise ValueError(f"max_in_flight must be >= 1, got {max_in_flight!r}")
        self.interval_ns = int(round(sample_interval * 1e9))
        self.rate = float(release_rate)
        self.max_in_flight = int(max_in_flight)
        self.aligned = bool(aligned) and self.interval_ns > 0
        self.origin_ns = int(origin_ns)
        self._rng = np.random.default_rng(np.random.SeedSequence(
            int(seed), spawn_key=(RELEASE_KEY, int(configuration), int(first_index))))
        self._next_poisson_ns = self.origin_ns
        self._last_end_ns = self.origin_ns
        self._last_end_s = self.origin_ns * 1e-9    # batch: stamps as float sums, as ever
        self._events: list[_Event] = []
        self._order = 0
        self.flights: dict[int, Flight] = {}        # in flight: id -> Flight
        self.released = 0
        self.finished = 0

    # --- releases ------------------------------------------------------------------

    def _on_grid(self, t_ns: int) -> int:
        """The first tick at or after t_ns (t_ns itself when not aligned)."""
        if not self.aligned:
            return t_ns
        k = -(-(t_ns - self.origin_ns) // self.interval_ns)
        return self.origin_ns + k * self.interval_ns

    def next_release_ns(self, earliest_ns: int | None = None) -> int:
        """When the next meteoroid would be released (without releasing it)."""
        t = self._next_poisson_ns if self.rate > 0.0 else self._last_end_ns
        if earliest_ns is not None:
            t = max(t, int(earliest_ns))
        ends = sorted(f.end_ns for f in self.flights.values() if f.end_ns > t)
        if len(ends) >= self.max_in_flight:
            t = ends[len(ends) - self.max_in_flight]
        return self._on_grid(t)

    def restart_poisson(self, now_ns: int) -> None:
        """Emission resumes at `now_ns`: the next Poisson time is drawn from there."""
        if self.rate > 0.0:
            self._next_poisson_ns = max(self._next_poisson_ns, int(now_ns))
        else:
            self._last_end_ns = max(self._last_end_ns, int(now_ns))

    def release(self, meteoroid_id: int, index: int, result, sample_times, flight_time: float,
                earliest_ns: int | None = None, at_ns: int | None = None) -> Flight:
        """Release one meteoroid: its Flight, with its samples scheduled.

        `sample_times` are the samples' times since release [s]; `at_ns`
        forces the release time (a `release_one` now), else `next_release_ns`.
        """
        duration = float(flight_time) if math.isfinite(flight_time) and flight_time > 0 else 0.0
        if not self.aligned and at_ns is None and self.rate == 0.0:
            # one after another on a float axis, each stamp round((release + t) * 1e9):
            # the stamps of every batch run and recorded bag so far, to the bit;
            # one flight in flight, so each regular sample is a tick of its own
            t_s = self._last_end_s
            t = int(round(t_s * 1e9))
            times = np.asarray(sample_times, dtype=float)
            stamps = np.round((t_s + times) * 1e9).astype(np.int64)
            ticks = stamps.copy() if self.interval_ns > 0 else np.full(len(stamps), NO_TICK)
            self._last_end_s = t_s + duration
            end = int(round(self._last_end_s * 1e9))
        else:
            # released on a tick; the integrator takes sample k at the first step
            # at or past k * sample_interval
            t = self.next_release_ns(earliest_ns) if at_ns is None else self._on_grid(int(at_ns))
            times = np.asarray(sample_times, dtype=float)
            stamps = t + np.round(times * 1e9).astype(np.int64)
            # the tick a sample belongs to: the last one at or before it (with more
            # than one tick in a step, the ticks it stepped over have no sample of it)
            if self.aligned:
                dt = self.interval_ns * 1e-9
                ticks = t + np.floor(times / dt + 1e-9).astype(np.int64) * self.interval_ns
            else:
                ticks = stamps.copy()
            end = max(t + int(round(duration * 1e9)), int(stamps.max(initial=t)))
            self._last_end_s = end * 1e-9
        if len(ticks) > 1:
            ticks[-1] = NO_TICK     # the last sample: where the flight left the domain
        flight = Flight(int(meteoroid_id), int(index), result, t, stamps, end, ticks)
        self.flights[flight.meteoroid_id] = flight
        self.released += 1
        self._last_end_ns = end
        if self.rate > 0.0 and at_ns is None:
            gap = self._rng.exponential(1.0 / self.rate)
            # the Poisson clock runs on its own: a release rounded up to its tick,
            # or held for a free place, does not push the later ones back
            self._next_poisson_ns += int(round(gap * 1e9))
        self._push(flight)
        return flight

    def _push(self, flight: Flight) -> None:
        k = flight.next_sample
        stamp = int(flight.stamps[k]) if k < len(flight.stamps) else flight.end_ns
        self._order += 1
        heapq.heappush(self._events, _Event(stamp, self._order, flight))

    def withdraw_unpublished(self) -> list[Flight]:
        """Take back the flights of which nothing was published yet (emission
        stopped): they are released again later, in index order."""
        back = [f for f in self.flights.values() if f.next_sample == 0 and not f.finished]
        if not back:
            return []
        ids = {f.meteoroid_id for f in back}
        self._events = [e for e in self._events if e.flight.meteoroid_id not in ids]
        heapq.heapify(self._events)
        for f in back:
            del self.flights[f.meteoroid_id]
            self.released -= 1
        ends = [f.end_ns for f in self.flights.values()]
        self._last_end_ns = max(ends) if ends else self.origin_ns
        self._last_end_s = self._last_end_ns * 1e-9
        return sorted(back, key=lambda f: f.index)

    # --- what is due ---------------------------------------------------------------

    def next_stamp(self) -> int | None:
        """The stamp of the earliest unpublished sample or end; None: nothing in flight."""
        return self._events[0].stamp if self._events else None

    def pop_due(self, horizon_ns: int):
        """The next group of events with one stamp <= horizon_ns, or None.

        Returns (stamp, samples, ends): `samples` the (flight, k) published
        at that stamp, `ends` the flights whose flight ends there (their
        final state follows their last sample).
        """
        if not self._events or self._events[0].stamp > horizon_ns:
            return None
        stamp = self._events[0].stamp
        samples, ends = [], []
        while self._events and self._events[0].stamp == stamp:
            flight = heapq.heappop(self._events).flight
            k = flight.next_sample
            if k < len(flight.stamps):
                samples.append((flight, k))
                flight.next_sample = k + 1
                self._push(flight)
            else:
                ends.append(flight)
        return stamp, samples, ends

    def finish(self, flight: Flight) -> None:
        flight.finished = True
        self.flights.pop(flight.meteoroid_id, None)
        self.finished += 1

    def in_flight_at(self, stamp_ns: int) -> int:
        return sum(1 for f in self.flights.values() if f.release_ns <= stamp_ns < f.end_ns)
