"""When a flight flies the rotation-averaged far field, and its account of it.

The method "averaging" flies the splitting (from the surface by default,
`surface_steps_per_rotation` steps per rotation inside `splitting_radius`;
with 0 DOP853 there) and, from `averaging_radius` outward, tries the
rotation-averaged slow equations of `rotation_averaging`: whenever their
switch conditions hold at the current state the flight goes on averaged,
and where they stop holding it goes back to the splitting, trying again
later (`_wait`: at least RETRY_FRACTION z / |v| of flight time; a try
costs one table lookup, and the torus quadrature only where that cheap
estimate passes). This module keeps that schedule and counts what was
averaged (`diagnostics`).
"""

from __future__ import annotations

import math

import numpy as np

from . import dynamics, rotation_averaging

RETRY_FRACTION = 0.02       # after a refused or ended averaged stretch: at least this * z / |v|
# a state this close inside averaging_radius counts as on it (a located
# crossing lands within 1e-11 of a radius, on either side)
CROSSING_SLACK = 1e-9


def _norm(v) -> float:
    """|v|, as np.linalg.norm computes it (the same bits) at a fraction of its
    call's cost: a flight asks for it several times per try."""
    return math.sqrt(float(v.dot(v)))


def _inside(y, radius: float) -> bool:
    """y lies inside radius; a state within CROSSING_SLACK of it counts as on it."""
    return _norm(y[0:3]) < radius * (1.0 - CROSSING_SLACK)


def boundary_inside(y, radius: float, outer: float) -> float:
    """min(radius, outer) while y lies inside radius (a segment stop located on
    it), else outer."""
    return min(radius, outer) if _inside(y, radius) else outer


class AveragingLeg:
    """The averaged stretches of one flight (inactive unless the method is averaging)."""

    def __init__(self, settings, params):
        self.active = settings.method == "averaging"
        self.radius = settings.averaging_radius * params.nucleus_radius
        self.limits = np.array([settings.averaging_impulse, settings.averaging_separatrix,
                                settings.averaging_resonances], dtype=float)
        self.step = float(settings.averaging_step)
        self.params = params
        self.next_try = 0.0
        self.record = np.zeros(3)          # macro steps, averaged time, rotations not resolved
        self.stretches = 0
        self.entry_radius = math.nan       # z of the first averaged stretch's start [Rc]
        self.averaged_distance = 0.0       # sum over stretches of the z flown averaged [Rc]
        self.resume = False                # the last stretch was cut short, not ended
        self.entry_spin = np.zeros(7)      # q and w of the state that entered it
        if self.active:
            rotation_averaging.compile_kernels(params)

    def inside(self, y) -> bool:
        """y lies inside averaging_radius, where no try is made."""
        return self.active and _inside(y, self.radius)

    def boundary(self, y, outer: float) -> float:
        """The radius at which the next splitting segment stops: averaging_radius
        while the flight is inside it, so that the first try is made there
        however the body accelerates on the way (a flight that starts from rest
        on the surface has no speed to time the try by), else `outer`."""
        return boundary_inside(y, self.radius, outer) if self.active else outer

    def stop_for_splitting(self, t: float, t_stop: float, soft: bool):
        """(t_stop, soft) for the next splitting segment from t: it ends by the next try."""
        if self.active and t < self.next_try < t_stop:
            return self.next_try, True
        return t_stop, soft

    def fly(self, y, t, t_stop, soft, steps, step_limit, outer):
        """An averaged stretch from y if one is due and the conditions hold there,
        or the rest of the stretch a sample time or a chunk's step limit cut
        short: (status, t, steps), or None (fly the splitting)."""
        if not self.active or (not self.resume and (t < self.next_try or self.inside(y))):
            return None
        z = _norm(y[0:3])
        plain = math.inf
        if self.resume:
            # go on from the same slow state, and rebuild the spin from the same
            # entry state, so that samples and chunks never change the flight
            y[6:13] = self.entry_spin
        else:
            estimate, plain = (rotation_averaging.entry_impulse(y, self.limits, self.params)
                               if z >= self.radius else (math.inf, math.inf))
            if not (estimate < self.limits[0]
                    and rotation_averaging.entry_holds(y, self.limits, self.params)):
                self.next_try = t + self._wait(y, plain)
                return None
            self.entry_spin = y[6:13].copy()
            self.stretches += 1
            if self.stretches == 1:
                self.entry_radius = z / self.params.nucleus_radius
        status, t, steps = rotation_averaging.averaged_segment(
            y, t, t_stop, soft, steps, step_limit, outer, self.step, self.limits,
            self.params, self.record)
        self.averaged_distance += (_norm(y[0:3]) - z) / self.params.nucleus_radius
        self.resume = status in (dynamics.SEGMENT_END, dynamics.STEP_LIMIT)
        if status == rotation_averaging.LEFT_AVERAGING:
            status = dynamics.SEGMENT_END
            self.next_try = t + self._wait(y, plain)
        return status, t, steps

    def _wait(self, y, estimate: float) -> float:
        """Flight time to the next try: RETRY_FRACTION z / |v|, or longer where the
        estimated impulse away from resonances (`entry_impulse`'s second value)
        says the conditions cannot hold before: it falls with the gas pressure,
        as z^-2, so it reaches the limit near z sqrt(eps / limit); half of the
        way there. Near a resonance the next try is the earliest: nu moves on
        with E and |L|."""
        z = _norm(y[0:3])
        speed = _norm(y[3:6])
        if not speed > 0.0:
            return 0.0
        target = self.radius
        if math.isfinite(estimate) and estimate > self.limits[0]:
            target = max(target, z * math.sqrt(estimate / self.limits[0]))
        return max(RETRY_FRACTION * z, 0.5 * (target - z)) / speed

    def diagnostics(self) -> dict:
        if not self.active:
            return {}
        return {"averaged_stretches": self.stretches, "averaged_from": self.entry_radius,
                "averaged_distance": self.averaged_distance,
                "averaged_steps": int(self.record[0]), "averaged_time": float(self.record[1]),
                "averaged_rotations": float(self.record[2])}
