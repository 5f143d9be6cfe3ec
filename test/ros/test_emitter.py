"""ros/emitter.py: release times and the merged sample stream (ROS-free)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from meteorot_ros.ros.emitter import NO_TICK, Schedule

NS = 1_000_000_000


def flight_times(seed: int, n: int, interval=60.0):
    """Sample times of `n` fake flights: the first step past each k x interval."""
    rng = np.random.default_rng(seed)
    flights = []
    for _ in range(n):
        duration = float(rng.uniform(2000.0, 8000.0))
        k = np.arange(0.0, duration, interval)
        times = list(k + rng.uniform(0.0, 0.3, size=len(k)) * (k > 0)) + [duration]
        flights.append((times, duration))
    return flights


def schedule(**kw) -> Schedule:
    args = dict(sample_interval=60.0, release_rate=0.0, max_in_flight=10**6, aligned=True,
                origin_ns=5000 * NS, seed=3, configuration=0, first_index=0)
    args.update(kw)
    return Schedule(**args)


def drain(s: Schedule, horizon=math.inf):
    groups = []
    while (group := s.pop_due(horizon)) is not None:
        stamp, samples, ends = group
        for flight in ends:
            s.finish(flight)
        groups.append(group)
    return groups


def test_batch_releases_one_after_another_on_the_float_axis():
    s = schedule(aligned=False, origin_ns=NS)
    offset = 1.0
    for i, (times, duration) in enumerate(flight_times(1, 5)):
        f = s.release(i, i, None, times, duration)
        assert f.stamps.tolist() == [int(round((offset + t) * 1e9)) for t in times]
        assert f.release_ns == int(round(offset * 1e9))
        offset += duration
        drain(s)
    assert s.released == s.finished == 5


def test_poisson_releases_follow_the_rate_on_the_tick_grid_and_repeat_with_the_seed():
    rate = 0.01
    def releases(seed):
        s = schedule(release_rate=rate, seed=seed)
        return [s.release(i, i, None, [0.0], 1.0).release_ns for i in range(2000)]
    first = releases(3)
    assert first == releases(3) and first != releases(4)
    assert all((r - 5000 * NS) % (60 * NS) == 0 for r in first)
    assert first == sorted(first)
    span = (first[-1] - first[0]) / NS
    expected = rate * span
    assert abs((len(first) - 1) - expected) <= 3.0 * math.sqrt(expected)


def test_max_in_flight_bounds_the_flights_at_every_stamp():
    s = schedule(release_rate=1.0, max_in_flight=4)
    flights = [s.release(i, i, None, times, d) for i, (times, d) in
               enumerate(flight_times(2, 12))]
    for stamp in sorted({st for f in flights for st in f.stamps}):
        assert sum(1 for f in flights if f.release_ns <= stamp < f.end_ns) <= 4


def test_samples_come_in_stamp_order_each_flight_ending_after_its_last_sample():
    s = schedule(release_rate=0.005)
    flights = [s.release(i, i, None, times, d) for i, (times, d) in
               enumerate(flight_times(3, 20))]
    seen, last = {}, -1
    for stamp, samples, ends in drain(s):
        assert stamp >= last
        last = stamp
        for flight, k in samples:
            assert flight.stamps[k] == stamp and seen.get(flight.meteoroid_id, -1) == k - 1
            seen[flight.meteoroid_id] = k
        for flight in ends:
            assert seen[flight.meteoroid_id] == len(flight.stamps) - 1
    assert len(seen) == 20 and not s.flights
    # every sample but the last has the tick at or before it, within one step
    for f in flights:
        for stamp, tick in zip(f.stamps[:-1], f.ticks[:-1]):
            assert 0 <= stamp - tick < 0.3 * NS + 1 and (tick - f.release_ns) % (60 * NS) == 0
        assert f.ticks[-1] == NO_TICK


def test_the_horizon_holds_back_what_the_clock_has_not_reached():
    s = schedule()
    times, duration = flight_times(4, 1)[0]
    f = s.release(0, 0, None, times, duration)
    horizon = f.release_ns + 600 * NS
    published = [stamp for stamp, _, _ in drain(s, horizon)]
    assert published and max(published) <= horizon
    assert s.next_stamp() > horizon


def test_a_withdrawn_release_goes_back_in_index_order():
    s = schedule(release_rate=0.01)
    for i, (times, d) in enumerate(flight_times(5, 6)):
        s.release(i, i, None, times, d)
    first = s.flights[0]
    s.pop_due(first.release_ns)                     # only the first flight's release
    back = s.withdraw_unpublished()
    assert [f.index for f in back] == sorted(f.index for f in back) and 0 not in \
        [f.index for f in back]
    assert list(s.flights) == [0] and s.released == 1


@pytest.mark.parametrize("bad", [{"sample_interval": -1.0}, {"release_rate": math.nan},
                                 {"max_in_flight": 0}])
def test_bad_settings_are_refused_by_name(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        schedule(**bad)
