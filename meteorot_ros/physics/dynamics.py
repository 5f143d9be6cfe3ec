"""Equations of motion and the compiled integrator (physics spec section 6).

State vector y (17 floats): position r (comet frame, 0:3), velocity v (3:6),
attitude quaternion q = (w, x, y, z), scalar first, rotating body vectors
into the comet frame (6:10), angular velocity w in the body frame (10:13),
and two first integrals of the torque-free motion carried along: the
rotational energy E (13) and the angular momentum L in the comet frame
(14:17), integrated from dE/dt = w . M and dL/dt = R(q) M. Without torque
their derivatives vanish, so they stay exact; after every accepted step w is
projected onto {w . I w = 2E, |I w| = |L|} and q is turned (about the axis
normal to both) so that R(q) I w points along L (a projection method, Hairer,
Lubich & Wanner, Geometric Numerical Integration, IV.4). The torque-free
drift of E, |L| and the direction of L is then at rounding level at any
tolerance, instead of growing with the number of rotations.

    dr/dt = v
    m dv/dt = R(q) F_body - G Mc m r / |r|^3
    I1 dw1/dt = M1 - (I3 - I2) w2 w3   (and cyclic)
    dq/dt = 1/2 q (x) (0, w)

Gas force and torque come from the shape's direction table (drag.py) times
rho_gas u^2, with u = v_gas(z) - v.e; the gas profile is the gas model's
tabulated v_gas(x) and ln(rho/Phi)(x) on a grid uniform in sqrt(ln x).

The integrator is the Dormand-Prince 8(5,3) embedded Runge-Kutta pair
(Hairer, Norsett & Wanner), its tableau written out in `dop853_tableau`, with
the error norm and step-size control, compiled with numba. It works in
segments so that the caller can take trajectory samples at fixed simulation
times without storing the integrator's own (much denser) steps.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from . import dop853_tableau as _dop853
from .drag import table_lookup

# Dormand-Prince 8(5,3): 12 stages, FSAL row appended for the error estimate
N_STAGES = _dop853.N_STAGES
RK_A = np.zeros((N_STAGES, N_STAGES))
for _i, _row in enumerate(_dop853.A):
    RK_A[_i, :len(_row)] = _row
RK_B = np.array(_dop853.B)
RK_C = np.array(_dop853.C)
RK_E3 = np.array(_dop853.E3)
RK_E5 = np.array(_dop853.E5)

STATE_SIZE = 17
DYNAMIC_SIZE = 13       # r, v, q, w: the components the error norm controls

# The version of the trajectories: bumped whenever a change to the right-hand
# side, the direction-table grid or the stepper alters them (a campaign's
# fingerprint holds it, and a campaign never mixes results of two versions).
# What each value stands for, as campaign.json files hold them: 1 an
# equi-angular table, 13 evaluations per step; 2 the Pade-mapped table, the
# rhs inlined, FSAL; 3 E and the comet-frame L carried, w and q projected
# onto them; 4 the default flight DOP853 to 1.3 Rc, then the splitting
# integrator (5 steps per rotation); 5 the splitting from the surface
# (surface_steps_per_rotation > 0) stops on splitting_radius and the averaging
# makes its first try on averaging_radius (the default flight unchanged).
KERNEL_VERSION = 5

# segment status codes returned by `integrate_segment`
SEGMENT_END = 0      # reached t_stop
REACHED_OUTER = 1    # z reached the outer radius (located to the tolerance)
FELL_BACK = 2        # z < Rc after lift-off
STEP_LIMIT = 3       # max_steps accepted steps
FAILED = 4           # non-finite state or step size underflow


class FlightRecord(NamedTuple):
    """Everything the compiled kernels need besides the state, as one record
    (numba passes a named tuple by value and reads its fields by name): a new
    term of the equations is a new field here, filled where the flight is set
    up (`ejection.flight_parameters`), and read where it acts. Scalars must be
    Python (or numpy) floats and `column` an int, so that every flight calls
    the same compiled specialisation."""

    table: np.ndarray           # (6, n+3, n+3, 6+) direction-table coefficients, D = 1 m
    column: int                 # first of the six force/torque columns in `table`
    size: float                 # D [m]
    mass: float                 # [kg]
    inertia: np.ndarray         # (3,) principal moments
    mu: float                   # G Mc
    nucleus_radius: float       # Rc
    production_flux: float      # Phi at the release distance
    u_max: float                # sqrt(ln x_max) of the gas profile grid
    speed: np.ndarray           # v_gas on the grid
    log_density: np.ndarray     # ln(rho_gas / Phi) on the grid


@njit(cache=True, inline="always", error_model="numpy")
def gas_state(z, flight):
    """(rho_gas, v_gas) at distance z, interpolated in u = sqrt(ln(z/Rc))."""
    speed, log_density = flight.speed, flight.log_density
    x = z / flight.nucleus_radius
    u = math.sqrt(math.log(x)) if x > 1.0 else 0.0
    n = speed.shape[0] - 1
    g = u / flight.u_max * n
    i = int(g)
    if i >= n:
        i = n - 1
    f = g - i
    v = speed[i] + f * (speed[i + 1] - speed[i])
    rho = flight.production_flux * math.exp(log_density[i]
                                            + f * (log_density[i + 1] - log_density[i]))
    return rho, v


@njit(cache=True, inline="always", error_model="numpy")
def _wrench(y, flight):
    """Gas force and torque in the body frame at state y, as a 6-tuple."""
    rx, ry, rz = y[0], y[1], y[2]
    inverse_z = 1.0 / math.sqrt(rx * rx + ry * ry + rz * rz)
    ex, ey, ez = rx * inverse_z, ry * inverse_z, rz * inverse_z
    rho, vg = gas_state(1.0 / inverse_z, flight)
    u = vg - (y[3] * ex + y[4] * ey + y[5] * ez)
    pressure = rho * u * u if u > 0.0 else 0.0
    qw, qx, qy, qz = y[6], y[7], y[8], y[9]
    # d = R(q)^T e: rotate the comet-frame flow direction into the body frame
    tx = 2.0 * (qy * ez - qz * ey)
    ty = 2.0 * (qz * ex - qx * ez)
    tz = 2.0 * (qx * ey - qy * ex)
    dx = ex - qw * tx + (qy * tz - qz * ty)
    dy = ey - qw * ty + (qz * tx - qx * tz)
    dz = ez - qw * tz + (qx * ty - qy * tx)
    c0, c1, c2, c3, c4, c5 = table_lookup(flight.table, dx, dy, dz, flight.column)
    fscale = pressure * flight.size * flight.size
    mscale = fscale * flight.size
    return (c0 * fscale, c1 * fscale, c2 * fscale, c3 * mscale, c4 * mscale, c5 * mscale)


@njit(cache=True, error_model="numpy")
def body_wrench(y, flight, out):
    """Gas force (out[0:3]) and torque (out[3:6]) in the body frame at state y."""
    w = _wrench(y, flight)
    for k in range(6):
        out[k] = w[k]


@njit(cache=True, inline="always", error_model="numpy")
def _to_comet(y, bx, by, bz):
    """R(q) b for the state's quaternion (body -> comet frame)."""
    qw, qx, qy, qz = y[6], y[7], y[8], y[9]
    tx = 2.0 * (qy * bz - qz * by)
    ty = 2.0 * (qz * bx - qx * bz)
    tz = 2.0 * (qx * by - qy * bx)
    return (bx + qw * tx + (qy * tz - qz * ty), by + qw * ty + (qz * tx - qx * tz),
            bz + qw * tz + (qx * ty - qy * tx))


@njit(cache=True, inline="always", error_model="numpy")
def rhs(y, flight, dy):
    """dy/dt of the state (r, v, q, w, E, L), written into dy (inlined into the stepper)."""
    fx, fy, fz, m1, m2, m3 = _wrench(y, flight)
    rx, ry, rz = y[0], y[1], y[2]
    z2 = rx * rx + ry * ry + rz * rz
    qw, qx, qy, qz = y[6], y[7], y[8], y[9]
    # R(q) F_body / m
    inverse_mass = 1.0 / flight.mass
    gx, gy, gz = _to_comet(y, fx, fy, fz)
    gravity = flight.mu / (z2 * math.sqrt(z2))
    dy[0] = y[3]
    dy[1] = y[4]
    dy[2] = y[5]
    dy[3] = gx * inverse_mass - gravity * rx
    dy[4] = gy * inverse_mass - gravity * ry
    dy[5] = gz * inverse_mass - gravity * rz
    w1, w2, w3 = y[10], y[11], y[12]
    # dq/dt = 1/2 q (x) (0, w)
    dy[6] = 0.5 * (-qx * w1 - qy * w2 - qz * w3)
    dy[7] = 0.5 * (qw * w1 + qy * w3 - qz * w2)
    dy[8] = 0.5 * (qw * w2 + qz * w1 - qx * w3)
    dy[9] = 0.5 * (qw * w3 + qx * w2 - qy * w1)
    i1, i2, i3 = flight.inertia[0], flight.inertia[1], flight.inertia[2]
    dy[10] = (m1 - (i3 - i2) * w2 * w3) / i1
    dy[11] = (m2 - (i1 - i3) * w3 * w1) / i2
    dy[12] = (m3 - (i2 - i1) * w1 * w2) / i3
    # first integrals of the torque-free motion: dE/dt = w . M, dL/dt = R(q) M
    dy[13] = w1 * m1 + w2 * m2 + w3 * m3
    dy[14], dy[15], dy[16] = _to_comet(y, m1, m2, m3)


@njit(cache=True, inline="always", error_model="numpy")
def _stage_sum(y, h, weights, K, stages, out):
    """out = y + h sum_k weights[k] K[k] over the first `stages` rows of K,
    skipping zero weights (the tableau's 16 zeros below the diagonal, 4 of
    the 12 solution weights); the inner loop runs over the state vector."""
    n = y.shape[0]
    for j in range(n):
        out[j] = 0.0
    for k in range(stages):
        a = weights[k]
        if a != 0.0:
            for j in range(n):
                out[j] += a * K[k, j]
    for j in range(n):
        out[j] = y[j] + h * out[j]


@njit(cache=True, error_model="numpy")
def _rk_step(y, f0, h, K, y_new, scratch, A, B, C, flight):
    """One DOP853 step from (y, f0) with step h; K[-1] = f(y_new) (FSAL).

    Stage sums skip the tableau's zero coefficients (50 of 66 below the
    diagonal are non-zero, 8 of 12 weights): `_stage_sum`.
    """
    n = y.shape[0]
    for j in range(n):
        K[0, j] = f0[j]
    for s in range(1, N_STAGES):
        _stage_sum(y, h, A[s], K, s, scratch)
        rhs(scratch, flight, K[s])
    _stage_sum(y, h, B, K, N_STAGES, y_new)
    rhs(y_new, flight, K[N_STAGES])


@njit(cache=True, error_model="numpy")
def _error_norm(y, y_new, K, h, E3, E5, atol, rtol):
    """scipy's DOP853 error norm (mixed 5th/3rd-order estimate) over r, v, q, w.

    E and L are left out: they are driven by the same torque as w and are
    integrated as accurately; controlling them too would only shorten steps.
    """
    n = DYNAMIC_SIZE
    err5 = 0.0
    err3 = 0.0
    for j in range(n):
        scale = atol[j] + max(abs(y[j]), abs(y_new[j])) * rtol
        e5 = 0.0
        e3 = 0.0
        for k in range(N_STAGES + 1):
            if E5[k] != 0.0 or E3[k] != 0.0:
                e5 += E5[k] * K[k, j]
                e3 += E3[k] * K[k, j]
        err5 += (e5 / scale) ** 2
        err3 += (e3 / scale) ** 2
    if err5 == 0.0 and err3 == 0.0:
        return 0.0
    denom = err5 + 0.01 * err3
    return abs(h) * err5 / math.sqrt(denom * n)


@njit(cache=True, error_model="numpy")
def _normalise_quaternion(y):
    norm = math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    for j in range(6, 10):
        y[j] /= norm


@njit(cache=True, error_model="numpy")
def set_first_integrals(y, inertia):
    """Fill y[13:17] with E and the comet-frame L of the state's w and q."""
    i1, i2, i3 = inertia[0], inertia[1], inertia[2]
    w1, w2, w3 = y[10], y[11], y[12]
    y[13] = 0.5 * (i1 * w1 * w1 + i2 * w2 * w2 + i3 * w3 * w3)
    lx, ly, lz = _to_comet(y, i1 * w1, i2 * w2, i3 * w3)
    y[14] = lx
    y[15] = ly
    y[16] = lz


# largest relative change of w the projection may make; anything larger is
# not an integration error (degenerate geometry) and is left alone
PROJECTION_LIMIT = 1e-3


@njit(cache=True, error_model="numpy")
def project_first_integrals(y, inertia):
    """Project w onto the carried E and |L|, then turn q so that R(q) I w is along L.

    w moves along the span of I w and I^2 w (the constraint gradients), by
    Newton's method on the two multipliers. Close to principal-axis rotation
    the two constraints coincide; then only |L| is imposed (E follows to
    second order). The quaternion is renormalised, then rotated by the
    smallest rotation that takes R(q) I w onto L, which leaves the phase about
    L untouched.
    """
    _normalise_quaternion(y)
    i1, i2, i3 = inertia[0], inertia[1], inertia[2]
    w1, w2, w3 = y[10], y[11], y[12]
    energy = y[13]
    lx, ly, lz = y[14], y[15], y[16]
    l2 = lx * lx + ly * ly + lz * lz
    w_norm = math.sqrt(w1 * w1 + w2 * w2 + w3 * w3)
    if energy > 0.0 and l2 > 0.0 and w_norm > 0.0:
        a1, a2, a3 = i1 * w1, i2 * w2, i3 * w3            # I w (gradient of E)
        b1, b2, b3 = i1 * a1, i2 * a2, i3 * a3            # I^2 w (gradient of |L|^2 / 2)
        dynamic_inertia = l2 / (2.0 * energy)
        i_min = min(i1, min(i2, i3))
        i_max = max(i1, max(i2, i3))
        v1, v2, v3 = w1, w2, w3
        for _ in range(3):
            c1, c2, c3 = i1 * v1, i2 * v2, i3 * v3
            g_e = 0.5 * (c1 * v1 + c2 * v2 + c3 * v3) - energy
            g_l = 0.5 * (c1 * c1 + c2 * c2 + c3 * c3 - l2)
            # d g / d lambda along (a, b)
            j11 = c1 * a1 + c2 * a2 + c3 * a3
            j12 = c1 * b1 + c2 * b2 + c3 * b3
            j21 = i1 * c1 * a1 + i2 * c2 * a2 + i3 * c3 * a3
            j22 = i1 * c1 * b1 + i2 * c2 * b2 + i3 * c3 * b3
            det = j11 * j22 - j12 * j21
            if (abs(det) > 1e-9 * abs(j11 * j22) and dynamic_inertia > i_min
                    and dynamic_inertia < i_max):
                la = (-g_e * j22 + g_l * j12) / det
                lb = (-g_l * j11 + g_e * j21) / det
                v1 += la * a1 + lb * b1
                v2 += la * a2 + lb * b2
                v3 += la * a3 + lb * b3
            else:
                la = -g_l / j21
                v1 += la * a1
                v2 += la * a2
                v3 += la * a3
        change = math.sqrt((v1 - w1) ** 2 + (v2 - w2) ** 2 + (v3 - w3) ** 2)
        if math.isfinite(change) and change <= PROJECTION_LIMIT * w_norm:
            y[10], y[11], y[12] = v1, v2, v3
        # turn the attitude: the rotation taking u = R(q) I w onto L
        ux, uy, uz = _to_comet(y, i1 * y[10], i2 * y[11], i3 * y[12])
        norms = math.sqrt((ux * ux + uy * uy + uz * uz) * l2)
        dot = ux * lx + uy * ly + uz * lz
        sw = norms + dot
        sx = uy * lz - uz * ly
        sy = uz * lx - ux * lz
        sz = ux * ly - uy * lx
        turn = math.sqrt(sx * sx + sy * sy + sz * sz)
        if sw > 0.0 and turn <= PROJECTION_LIMIT * sw:
            norm = math.sqrt(sw * sw + turn * turn)
            sw /= norm
            sx /= norm
            sy /= norm
            sz /= norm
            qw, qx, qy, qz = y[6], y[7], y[8], y[9]
            y[6] = sw * qw - sx * qx - sy * qy - sz * qz
            y[7] = sw * qx + sx * qw + sy * qz - sz * qy
            y[8] = sw * qy - sx * qz + sy * qw + sz * qx
            y[9] = sw * qz + sx * qy - sy * qx + sz * qw
            _normalise_quaternion(y)


@njit(cache=True, inline="always", error_model="numpy")
def secant_bracket(h_cross, z_try, outer_radius, h_lo, z_lo, h_hi, z_hi):
    """One secant iteration's bookkeeping when locating z = outer_radius:
    (done, h_lo, z_lo, h_hi, z_hi), done when z_try is within 1e-11 relative."""
    if abs(z_try - outer_radius) <= 1e-11 * outer_radius:
        return True, h_lo, z_lo, h_hi, z_hi
    if z_try < outer_radius:
        return False, h_cross, z_try, h_hi, z_hi
    return False, h_lo, z_lo, h_cross, z_try


@njit(cache=True, error_model="numpy")
def _locate_crossing(y, f0, h_step, z_new, outer_radius, K, y_new, y_try, scratch, A, B, C,
                     flight):
    """The step length from the accepted state y at which z reaches
    `outer_radius` (secant iteration, to 1e-11 relative); y_try holds the
    state there. `y_new` is the full step's state, at z_new >= outer_radius."""
    n = y.shape[0]
    z_old = math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2)
    h_lo, z_lo = 0.0, z_old
    h_hi, z_hi = h_step, z_new
    for j in range(n):
        y_try[j] = y_new[j]
    h_cross = h_step
    for _ in range(30):
        h_cross = h_lo + (outer_radius - z_lo) * (h_hi - h_lo) / (z_hi - z_lo)
        _rk_step(y, f0, h_cross, K, y_try, scratch, A, B, C, flight)
        z_try = math.sqrt(y_try[0] ** 2 + y_try[1] ** 2 + y_try[2] ** 2)
        done, h_lo, z_lo, h_hi, z_hi = secant_bracket(h_cross, z_try, outer_radius,
                                                      h_lo, z_lo, h_hi, z_hi)
        if done:
            break
    return h_cross


@njit(cache=True, error_model="numpy")
def integrate_segment(y, f0, fresh, t, h, t_stop, soft_stop, steps, max_steps, outer_radius,
                      lifted_off, atol, rtol, A, B, C, E3, E5, flight):
    """Advance y (in place) from t towards t_stop with adaptive DOP853 steps.

    `f0` holds dy/dt at y between calls (computed here when `fresh`), so that
    cutting a flight into segments does not change it. With `soft_stop` the
    segment ends after the first accepted step at or beyond t_stop and the
    step sequence is exactly that of one uninterrupted call (trajectory
    samples then never perturb the result); otherwise the last step lands on
    t_stop exactly.

    Returns (status, t, h, steps, lifted_off). Stops early when z reaches
    `outer_radius` (the crossing is located by secant iteration on the last
    step, so the final state lies on the boundary to ~1e-11 relative), when z
    drops below Rc after lift-off, at `max_steps`, or on failure.
    """
    n = y.shape[0]
    K = np.empty((N_STAGES + 1, n))
    y_new = np.empty(n)
    y_try = np.empty(n)
    scratch = np.empty(n)
    if fresh:
        rhs(y, flight, f0)
    h_min_factor = 1e-14
    while True:
        if t >= t_stop:
            return SEGMENT_END, t, h, steps, lifted_off
        if steps >= max_steps:
            return STEP_LIMIT, t, h, steps, lifted_off
        last = False
        h_step = h
        if h_step <= h_min_factor * max(1.0, abs(t)):
            return FAILED, t, h, steps, lifted_off
        # the last step of a segment lands exactly on t_stop (never an ulp short)
        if not soft_stop and t + h_step * (1.0 + 1e-9) >= t_stop:
            h_step = t_stop - t
            last = True
        _rk_step(y, f0, h_step, K, y_new, scratch, A, B, C, flight)
        err = _error_norm(y, y_new, K, h_step, E3, E5, atol, rtol)
        if not math.isfinite(err):
            h = 0.2 * h_step
            continue
        if err > 1.0:
            h = h_step * max(0.2, 0.9 * err ** (-1.0 / 8.0))
            continue
        factor = 10.0 if err == 0.0 else min(10.0, 0.9 * err ** (-1.0 / 8.0))
        z_new = math.sqrt(y_new[0] ** 2 + y_new[1] ** 2 + y_new[2] ** 2)
        if z_new >= outer_radius:
            h_cross = _locate_crossing(y, f0, h_step, z_new, outer_radius, K, y_new, y_try,
                                       scratch, A, B, C, flight)
            for j in range(n):
                y[j] = y_try[j]
            project_first_integrals(y, flight.inertia)
            return REACHED_OUTER, t + h_cross, h, steps + 1, lifted_off
        # FSAL: the last stage is dy/dt at y_new; the projection moves w and q
        # by about the local error, which changes dy/dt by J dy and the next
        # step by h b1 J dy (b1 = 0.054, h |J| ~ 1): a few per cent of the
        # local error, so the next step starts from K[-1] rather than paying
        # a 13th evaluation
        for j in range(n):
            y[j] = y_new[j]
            f0[j] = K[N_STAGES, j]
        project_first_integrals(y, flight.inertia)
        steps += 1
        t = t_stop if last else t + h_step
        if not math.isfinite(z_new):
            return FAILED, t, h, steps, lifted_off
        if z_new > flight.nucleus_radius:
            lifted_off = True
        elif lifted_off and z_new < flight.nucleus_radius:
            return FELL_BACK, t, h, steps, lifted_off
        if not last:
            h = h_step * factor


@njit(cache=True, error_model="numpy")
def rhs_benchmark_loop(y, count, flight):
    """`count` evaluations of the current rhs (the benchmark's figure of the
    current right-hand side; its baseline is the frozen right-hand side in
    `meteorot_ros.benchmark`)."""
    dy = np.empty(STATE_SIZE)
    total = 0.0
    for i in range(count):
        y[12] = 0.3 + 1e-9 * i
        rhs(y, flight, dy)
        total += dy[3]
    return total


@njit(cache=True, error_model="numpy")
def table_benchmark_loop(table, column, directions, loops):
    """`loops` passes of compiled table lookups over the given directions."""
    total = 0.0
    for _ in range(loops):
        for k in range(directions.shape[0]):
            c = table_lookup(table, directions[k, 0], directions[k, 1], directions[k, 2],
                             column)
            total += c[0]
    return total
