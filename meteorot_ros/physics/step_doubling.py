"""Classical RK4 with step-doubling error control: the paper's kind of integrator.

An opt-in integrator (`IntegratorSettings.method = "rk4"`) that flies the
equations of `dynamics` as a 2014 study would have: the classical
fourth-order Runge-Kutta step, its size set by step doubling, as in the
`rkqc` driver of Numerical Recipes (Press et al. 1986, section 15.2). Each
step of length h is taken twice, as one step of h and as two of h/2; their
difference Delta estimates the local error. The step is accepted when

    max_j |Delta_j| / (|y_j| + |h dy_j/dt| + 1e-30)  <=  tolerance

over r, v, q and w (the carried E and L are left out, as in DOP853's norm),
and the next one is 0.9 h err^-1/5 (at most 4 h); a rejected one is retried
with 0.9 h err^-1/4. With `local_extrapolation` the two half steps are
corrected by Delta / 15 (Richardson extrapolation, rkqc's choice: formally
fifth order, but its error is no longer estimated); without it the two half
steps are kept as they are. 11 right-hand sides per accepted step.

Unlike the default integrators nothing is projected onto the first
integrals: only the quaternion is renormalised after each step (which
changes neither E nor |L|). The carried E and L (state 13:17) are
integrated along from dE/dt = w . M and dL/dt = R(q) M, so at the end of a
flight E(w) / E_carried - 1 and |I w| / |L_carried| - 1 are the drift the
integrator accumulated (in torque-free rotation the carried values are
exact). The number of rotations flown, sum |w| h / 2 pi, is counted too.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .dynamics import (DYNAMIC_SIZE, FAILED, FELL_BACK, REACHED_OUTER, SEGMENT_END, STEP_LIMIT,
                       _normalise_quaternion, rhs, secant_bracket)

SAFETY = 0.9
GROW = -0.2
SHRINK = -0.25
MAX_GROWTH = 4.0
# below this error the step grows by MAX_GROWTH: (MAX_GROWTH / SAFETY) ** (1 / GROW)
ERROR_CONDITION = (MAX_GROWTH / SAFETY) ** (1.0 / GROW)
TINY = 1e-30
DIAGNOSTICS_SIZE = 2            # rotations flown, rejected steps


@njit(cache=True, error_model="numpy")
def rk4_step(y, f0, h, k2, k3, k4, scratch, out, flight):
    """One classical RK4 step of length h from (y, f0 = dy/dt at y) into out."""
    n = y.shape[0]
    half = 0.5 * h
    for j in range(n):
        scratch[j] = y[j] + half * f0[j]
    rhs(scratch, flight, k2)
    for j in range(n):
        scratch[j] = y[j] + half * k2[j]
    rhs(scratch, flight, k3)
    for j in range(n):
        scratch[j] = y[j] + h * k3[j]
    rhs(scratch, flight, k4)
    sixth = h / 6.0
    for j in range(n):
        out[j] = y[j] + sixth * (f0[j] + 2.0 * (k2[j] + k3[j]) + k4[j])


@njit(cache=True, error_model="numpy")
def doubled_step(y, f0, h, extrapolate, work, y_new, flight):
    """One step of h taken as one RK4 step and as two of h/2; y_new holds the
    two half steps (corrected by Delta / 15 with `extrapolate`). Returns the
    scaled error max_j |Delta_j| / (|y_j| + |h f0_j| + TINY) over r, v, q, w.

    `work` is a (6, n) scratch array."""
    n = y.shape[0]
    k2, k3, k4, scratch, y_full, f_mid = work[0], work[1], work[2], work[3], work[4], work[5]
    half = 0.5 * h
    rk4_step(y, f0, half, k2, k3, k4, scratch, y_new, flight)
    rhs(y_new, flight, f_mid)
    # the second half step starts from y_new: keep it in y_full for a moment
    for j in range(n):
        y_full[j] = y_new[j]
    rk4_step(y_full, f_mid, half, k2, k3, k4, scratch, y_new, flight)
    rk4_step(y, f0, h, k2, k3, k4, scratch, y_full, flight)
    err = 0.0
    for j in range(DYNAMIC_SIZE):
        scale = abs(y[j]) + abs(h * f0[j]) + TINY
        e = abs(y_new[j] - y_full[j]) / scale
        if e > err or e != e:
            err = e
    if extrapolate:
        for j in range(n):
            y_new[j] += (y_new[j] - y_full[j]) / 15.0
    return err


@njit(cache=True, error_model="numpy")
def rk4_segment(y, f0, fresh, t, h, t_stop, soft_stop, steps, max_steps, outer_radius,
                lifted_off, tolerance, extrapolate, diagnostics, flight):
    """Advance y (in place) from t towards t_stop with step-doubling RK4 steps.

    The contract of `dynamics.integrate_segment`: f0 holds dy/dt at y between
    calls (computed here when `fresh`); with `soft_stop` the segment ends
    after the first accepted step at or beyond t_stop, otherwise the last
    step lands on t_stop; it stops at the outer radius (located by secant
    iteration on single RK4 steps from the last accepted state), on falling
    back below Rc after lift-off, at max_steps and on failure. diagnostics[0]
    accumulates the rotations flown, diagnostics[1] the rejected steps.
    Returns (status, t, h, steps, lifted_off).
    """
    n = y.shape[0]
    work = np.empty((6, n))
    y_new = np.empty(n)
    y_try = np.empty(n)
    if fresh:
        rhs(y, flight, f0)
    while True:
        if t >= t_stop:
            return SEGMENT_END, t, h, steps, lifted_off
        if steps >= max_steps:
            return STEP_LIMIT, t, h, steps, lifted_off
        h_step = h
        last = False
        if h_step <= 1e-14 * max(1.0, abs(t)):
            return FAILED, t, h, steps, lifted_off
        if not soft_stop and t + h_step * (1.0 + 1e-9) >= t_stop:
            h_step = t_stop - t
            last = True
        err = doubled_step(y, f0, h_step, extrapolate, work, y_new, flight) / tolerance
        if not math.isfinite(err):
            h = 0.25 * h_step
            diagnostics[1] += 1.0
            continue
        if err > 1.0:
            h = SAFETY * h_step * max(err ** SHRINK, 0.1)
            diagnostics[1] += 1.0
            continue
        w_norm = math.sqrt(y[10] ** 2 + y[11] ** 2 + y[12] ** 2)
        z_new = math.sqrt(y_new[0] ** 2 + y_new[1] ** 2 + y_new[2] ** 2)
        if z_new >= outer_radius:
            h_cross = _locate_crossing(y, f0, h_step, z_new, outer_radius, work, y_new, y_try,
                                       flight)
            for j in range(n):
                y[j] = y_try[j]
            _normalise_quaternion(y)
            diagnostics[0] += w_norm * h_cross / (2.0 * math.pi)
            return REACHED_OUTER, t + h_cross, h, steps + 1, lifted_off
        for j in range(n):
            y[j] = y_new[j]
        _normalise_quaternion(y)
        rhs(y, flight, f0)
        diagnostics[0] += w_norm * h_step / (2.0 * math.pi)
        steps += 1
        t = t_stop if last else t + h_step
        if not math.isfinite(z_new):
            return FAILED, t, h, steps, lifted_off
        if z_new > flight.nucleus_radius:
            lifted_off = True
        elif lifted_off and z_new < flight.nucleus_radius:
            return FELL_BACK, t, h, steps, lifted_off
        if not last:
            h = SAFETY * h_step * err ** GROW if err > ERROR_CONDITION else MAX_GROWTH * h_step


@njit(cache=True, error_model="numpy")
def _locate_crossing(y, f0, h_step, z_new, outer_radius, work, y_new, y_try, flight):
    """The step length from y at which z reaches outer_radius (secant iteration
    on single RK4 steps, to 1e-11 relative); y_try holds the state there."""
    n = y.shape[0]
    k2, k3, k4, scratch = work[0], work[1], work[2], work[3]
    z_old = math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2)
    h_lo, z_lo = 0.0, z_old
    h_hi, z_hi = h_step, z_new
    for j in range(n):
        y_try[j] = y_new[j]
    h_cross = h_step
    for _ in range(30):
        h_cross = h_lo + (outer_radius - z_lo) * (h_hi - h_lo) / (z_hi - z_lo)
        rk4_step(y, f0, h_cross, k2, k3, k4, scratch, y_try, flight)
        z_try = math.sqrt(y_try[0] ** 2 + y_try[1] ** 2 + y_try[2] ** 2)
        done, h_lo, z_lo, h_hi, z_hi = secant_bracket(h_cross, z_try, outer_radius,
                                                      h_lo, z_lo, h_hi, z_hi)
        if done:
            break
    return h_cross


def free_rotor_drift(inertia, w0, rotations: float, tolerance: float, extrapolate: bool,
                     chunk_steps: int = 1_000_000) -> dict:
    """Fly the torque-free rotor (no gas, no gravity) from body-frame w0 for
    about `rotations` rotations with step-doubling RK4; its drift.

    Returns E / E0 - 1, |L| / |L0| - 1 and Id / Id0 - 1 (Id = |L|^2 / 2E, which
    sets the polhode and the tumbling angle), the rotations flown, accepted
    and rejected steps and the right-hand sides they cost (11 per attempt)."""
    from .dynamics import STATE_SIZE, FlightRecord, set_first_integrals
    inertia = np.ascontiguousarray(inertia, dtype=float)
    w0 = np.asarray(w0, dtype=float)
    y = np.zeros(STATE_SIZE)
    y[0] = 1.0                       # r = (1, 0, 0) m: the gas state needs z > 0
    y[6] = 1.0                       # q = identity
    y[10:13] = w0
    set_first_integrals(y, inertia)
    table = np.zeros((6, 5, 5, 6))
    profile = np.zeros(2)
    flight = FlightRecord(table, 0, 1.0, 1.0, inertia, 0.0, 1.0, 0.0, 1.0, profile, profile)
    spin = math.sqrt(float(w0 @ w0))
    t_stop = rotations * 2.0 * math.pi / spin
    f0 = np.empty(STATE_SIZE)
    counters = np.zeros(DIAGNOSTICS_SIZE)
    t, h, steps, fresh = 0.0, 1e-3 * 2.0 * math.pi / spin, 0, True
    while t < t_stop:
        status, t, h, steps, _ = rk4_segment(y, f0, fresh, t, h, t_stop, False, steps,
                                             steps + chunk_steps, math.inf, True, tolerance,
                                             extrapolate, counters, flight)
        fresh = False
        if status not in (SEGMENT_END, STEP_LIMIT):
            raise RuntimeError(f"free rotor stopped with status {status} at t = {t}")
    l0 = inertia * w0
    l1 = inertia * y[10:13]
    e0 = 0.5 * float(w0 @ l0)
    e1 = 0.5 * float(y[10:13] @ l1)
    id0 = float(l0 @ l0) / (2.0 * e0)
    id1 = float(l1 @ l1) / (2.0 * e1)
    return {"energy_drift": e1 / e0 - 1.0,
            "angular_momentum_drift": math.sqrt(float(l1 @ l1) / float(l0 @ l0)) - 1.0,
            "dynamic_inertia_drift": id1 / id0 - 1.0, "rotations": float(counters[0]),
            "steps": steps, "rejected_steps": int(counters[1]),
            "rhs_evaluations": 11 * (steps + int(counters[1]))}
