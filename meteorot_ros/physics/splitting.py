"""The splitting integrator: the default flight beyond `splitting_radius`.

The same 17-float state as `dynamics` (r, v, q, w, E, L). One step of length
h is a Strang composition

    K(h/2)  D(h)  K(h/2)

- kick K(dt): the gas force and torque and gravity act for dt at fixed r and
  attitude: v += dt (R(q) F / m - G Mc r / |r|^3), L_body += dt M, and the
  carried first integrals follow exactly: L_comet += dt R(q) M,
  E += w . dL + dL . I^-1 dL / 2.
- drift D(h): r += h v, and the torque-free rigid body moves for h by a
  splitting into exact flows (`free_rotor`): the Casimir part |L|^2 / (2 I2)
  (the body turns about L, taken exactly) and the two small-rate axis terms
  (1/I_a - 1/I2) L_a^2 / 2, a = 1, 3, composed symmetrically. Every piece
  keeps |L| and the comet-frame L exactly. On a test rotor it errs much
  less than the splitting of Dullweber, Leimkuhler & McLachlan (J. Chem.
  Phys. 107, 5840, 1997) into the three axis terms, at fewer rotations per
  step (the figure: docs/guides/architecture.md). Then w is moved back onto
  the carried E at fixed |L|, q turning with it (`project_energy`), so
  that between kicks E, |L| and L are those
  of the torque-free motion to rounding error; what the splitting still
  gets wrong is the phase along the polhode and about L, O(h^2).

The direction table is read once per step: the kick at the end of a step
and the kick at the start of the next one share the table coefficients, the
gas state and gravity at the same r and q (`cache`); only the pressure
rho (v_gas - v.e)^2 is recomputed with the kicked velocity.

Step size: h = 2 pi / (N w_eff) with N = `steps_per_rotation` and
w_eff = |w| + sqrt(|I^-1 M|) (the spin, or the rate at which the torque spins
the body up from rest), at most `TRANSLATION_FRACTION` z / |v|, and at most
the time in which the gas force would move the body that far from rest.
The method is second order in h (tests measure it on the exact
Euler-Poinsot solution and on constant torque). One table evaluation, three
small axis turns and one turn about L per step, against 12 evaluations and
the stage sums of a DOP853 step, so a step costs a fraction of a DOP853 step
(the measured figures: docs/studies/performance.md).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .drag import table_lookup
from .dynamics import (FAILED, FELL_BACK, REACHED_OUTER, SEGMENT_END, STEP_LIMIT, gas_state,
                       secant_bracket)

TRANSLATION_FRACTION = 1e-3     # h <= this * z / |v|
# w is projected onto the carried E after every PROJECT_EVERY-th step (counted
# over the flight, so segments do not change it) and after the last step of
# a hard-stopped segment and on the outer boundary. With a step size that
# follows |w| along the polhode the splitting is not symplectic and E drifts
# (0.46 of E over 1e3 rotations at 16 steps each, unprojected); the local E
# error is ~1e-3 per step there, so every step it is
PROJECT_EVERY = 1
CACHE_SIZE = 13                 # c0..c5 (force, torque per unit pressure), e, rho, v_gas, gravity/z


@njit(cache=True, inline="always", error_model="numpy")
def body_to_comet(q0, q1, q2, q3, bx, by, bz):
    """R(q) b (body -> comet) for the quaternion (q0, q1, q2, q3), scalar first."""
    tx = 2.0 * (q2 * bz - q3 * by)
    ty = 2.0 * (q3 * bx - q1 * bz)
    tz = 2.0 * (q1 * by - q2 * bx)
    return (bx + q0 * tx + (q2 * tz - q3 * ty), by + q0 * ty + (q3 * tx - q1 * tz),
            bz + q0 * tz + (q1 * ty - q2 * tx))


@njit(cache=True, inline="always", error_model="numpy")
def quaternion_product(a0, a1, a2, a3, b0, b1, b2, b3):
    """a (x) b for quaternions scalar first (one order of operations for every
    caller, so that the kernels round alike)."""
    return (a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + b0 * a1 + (a2 * b3 - a3 * b2),
            a0 * b2 + b0 * a2 + (a3 * b1 - a1 * b3),
            a0 * b3 + b0 * a3 + (a1 * b2 - a2 * b1))


@njit(cache=True, inline="always", error_model="numpy")
def set_attitude(y, r0, r1, r2, r3):
    """y's attitude <- the quaternion r, normalised."""
    norm = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3)
    y[6], y[7], y[8], y[9] = r0 / norm, r1 / norm, r2 / norm, r3 / norm


@njit(cache=True, error_model="numpy")
def fill_cache(y, cache, flight):
    """Everything a kick needs at y's position and attitude: one table lookup."""
    rx, ry, rz = y[0], y[1], y[2]
    z = math.sqrt(rx * rx + ry * ry + rz * rz)
    ex, ey, ez = rx / z, ry / z, rz / z
    rho, vg = gas_state(z, flight)
    # d = R(q)^T e: the flow direction in the body frame
    dx, dy, dz = body_to_comet(y[6], -y[7], -y[8], -y[9], ex, ey, ez)
    c = table_lookup(flight.table, dx, dy, dz, flight.column)
    s2 = flight.size * flight.size
    s3 = s2 * flight.size
    for k in range(3):
        cache[k] = c[k] * s2
        cache[k + 3] = c[k + 3] * s3
    cache[6], cache[7], cache[8] = ex, ey, ez
    cache[9], cache[10] = rho, vg
    cache[11] = flight.mu / (z * z * z)
    cache[12] = z


@njit(cache=True, error_model="numpy")
def kick(y, cache, dt, mass, inertia):
    """Force, gravity and torque act for dt at fixed r and q (pressure from the current v)."""
    u = cache[10] - (y[3] * cache[6] + y[4] * cache[7] + y[5] * cache[8])
    p = cache[9] * u * u if u > 0.0 else 0.0
    q0, q1, q2, q3 = y[6], y[7], y[8], y[9]
    fx, fy, fz = body_to_comet(q0, q1, q2, q3, p * cache[0], p * cache[1], p * cache[2])
    a = dt / mass
    g = dt * cache[11]
    y[3] += a * fx - g * y[0]
    y[4] += a * fy - g * y[1]
    y[5] += a * fz - g * y[2]
    d1, d2, d3 = dt * p * cache[3], dt * p * cache[4], dt * p * cache[5]    # dL, body frame
    i1, i2, i3 = inertia[0], inertia[1], inertia[2]
    y[13] += (y[10] * d1 + y[11] * d2 + y[12] * d3
              + 0.5 * (d1 * d1 / i1 + d2 * d2 / i2 + d3 * d3 / i3))
    y[10] += d1 / i1
    y[11] += d2 / i2
    y[12] += d3 / i3
    lx, ly, lz = body_to_comet(q0, q1, q2, q3, d1, d2, d3)
    y[14] += lx
    y[15] += ly
    y[16] += lz


@njit(cache=True, inline="always", error_model="numpy")
def _axis_turn(l, q, axis, theta):
    """Exact flow of L_a^2 / (2 I_a) over the time that turns the body by
    phi = 2 atan(theta / 2) = theta (1 - theta^2 / 12 + ...) about body axis a.

    Body-frame L turns by -phi about the axis (the Cayley transform of theta:
    cos phi = (1 - t^2) / (1 + t^2), sin phi = 2 t / (1 + t^2), t = theta / 2),
    q becomes q (x) (cos, sin e_a)(phi / 2), with cos(phi / 2) = 1 / sqrt(1 + t^2):
    a rotation exact to rounding for one square root and no trigonometric
    function. The time distortion phi / theta - 1 is even in theta and of
    order h^2, so the composition stays symmetric and second order.
    """
    t = 0.5 * theta
    t2 = t * t
    inverse = 1.0 / (1.0 + t2)
    cf = (1.0 - t2) * inverse
    sf = 2.0 * t * inverse
    c = math.sqrt(inverse)
    s = t * c
    i = (axis + 1) % 3
    j = (axis + 2) % 3
    li, lj = l[i], l[j]
    l[i] = cf * li + sf * lj
    l[j] = -sf * li + cf * lj
    q0 = q[0]
    qa = q[1 + axis]
    qi = q[1 + i]
    qj = q[1 + j]
    q[0] = c * q0 - s * qa
    q[1 + axis] = c * qa + s * q0
    q[1 + i] = c * qi + s * qj
    q[1 + j] = c * qj - s * qi


@njit(cache=True, error_model="numpy")
def free_rotor(y, h, inertia, l, q):
    """Torque-free rotation of y's attitude and w for time h; l, q scratch.

    H = |L|^2 / (2 I2) + (1/I1 - 1/I2) L1^2 / 2 + (1/I3 - 1/I2) L3^2 / 2. The first
    term is a Casimir: its flow (the body turns about L by h |L| / I2, L_body
    fixed) commutes with the rest and is taken exactly, with true sine and
    cosine. The rest is split symmetrically, R1(h/2) R3(h) R1(h/2), into
    axis turns whose rates are the small differences of the inverse moments
    (after Fasso 2003, comparison of rigid-body splittings; the DLM 1-2-3-2-1
    splitting of all three terms errs several times more on the same body).
    Every piece keeps |L| and the comet-frame L exactly.
    """
    for k in range(3):
        l[k] = inertia[k] * y[10 + k]
    for k in range(4):
        q[k] = y[6 + k]
    half = 0.5 * h
    r1 = 1.0 / inertia[0] - 1.0 / inertia[1]
    r3 = 1.0 / inertia[2] - 1.0 / inertia[1]
    _axis_turn(l, q, 0, half * r1 * l[0])
    _axis_turn(l, q, 2, h * r3 * l[2])
    _axis_turn(l, q, 0, half * r1 * l[0])
    norm = math.sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2])
    if norm > 0.0:
        angle = 0.5 * h * norm / inertia[1]
        c = math.cos(angle)
        s = math.sin(angle) / norm
        # q <- q (x) (c, s L_body)
        p1, p2, p3 = s * l[0], s * l[1], s * l[2]
        q[0], q[1], q[2], q[3] = quaternion_product(q[0], q[1], q[2], q[3], c, p1, p2, p3)
    for k in range(3):
        y[10 + k] = l[k] / inertia[k]
    for k in range(4):
        y[6 + k] = q[k]


@njit(cache=True, error_model="numpy")
def project_energy(y, inertia):
    """Move w onto the carried energy E = y[13] at fixed |L|, and turn q with it so
    that the comet-frame L = R(q) I w does not move.

    Body-frame L moves along the tangent of its sphere, against the tangential
    part g of dE/dL = w (Newton on lambda in L - lambda g, twice, renormalised
    to |L|); the attitude then turns by the rotation taking the new body-frame
    L onto the old one. Near principal-axis rotation E is stationary on the
    sphere (g -> 0) and the state is left alone; so is a correction of more
    than 10 % of |L| (not an integration error). |L| is set to the carried
    comet-frame |L| (rounding would otherwise random-walk it).
    """
    i1, i2, i3 = inertia[0], inertia[1], inertia[2]
    a1, a2, a3 = i1 * y[10], i2 * y[11], i3 * y[12]        # L, body frame
    a_2 = a1 * a1 + a2 * a2 + a3 * a3
    l2 = y[14] * y[14] + y[15] * y[15] + y[16] * y[16]    # the carried |L|^2
    if not (l2 > 0.0 and a_2 > 0.0 and y[13] > 0.0):
        return
    b1, b2, b3 = a1, a2, a3
    for _ in range(3):
        w1, w2, w3 = b1 / i1, b2 / i2, b3 / i3
        dot = (w1 * b1 + w2 * b2 + w3 * b3) / l2
        g1, g2, g3 = w1 - dot * b1, w2 - dot * b2, w3 - dot * b3
        gg = g1 * g1 + g2 * g2 + g3 * g3
        if not gg > 1e-14 * (w1 * w1 + w2 * w2 + w3 * w3):
            return
        lam = (0.5 * dot * l2 - y[13]) / gg
        b1, b2, b3 = b1 - lam * g1, b2 - lam * g2, b3 - lam * g3
        scale = math.sqrt(l2 / (b1 * b1 + b2 * b2 + b3 * b3))
        b1, b2, b3 = b1 * scale, b2 * scale, b3 * scale
    change = (b1 - a1) ** 2 + (b2 - a2) ** 2 + (b3 - a3) ** 2
    if not change <= 0.01 * l2:
        return
    # p: the rotation taking the new L (b) onto the old one (a); q <- q (x) p
    p0 = math.sqrt(a_2 * l2) + (b1 * a1 + b2 * a2 + b3 * a3)
    p1, p2, p3 = b2 * a3 - b3 * a2, b3 * a1 - b1 * a3, b1 * a2 - b2 * a1
    norm = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3)
    p0, p1, p2, p3 = p0 / norm, p1 / norm, p2 / norm, p3 / norm
    r0, r1, r2, r3 = quaternion_product(y[6], y[7], y[8], y[9], p0, p1, p2, p3)
    set_attitude(y, r0, r1, r2, r3)
    y[10], y[11], y[12] = b1 / i1, b2 / i2, b3 / i3


@njit(cache=True, error_model="numpy")
def step_size(y, cache, steps_per_rotation, mass, inertia):
    """h = 2 pi / (N w_eff), w_eff = |w| + sqrt(|I^-1 M|); and h at most
    TRANSLATION_FRACTION z / |v| and the time in which the gas force alone
    would move the body by that much from rest."""
    u = cache[10] - (y[3] * cache[6] + y[4] * cache[7] + y[5] * cache[8])
    p = cache[9] * u * u if u > 0.0 else 0.0
    a1 = p * cache[3] / inertia[0]
    a2 = p * cache[4] / inertia[1]
    a3 = p * cache[5] / inertia[2]
    rate = (math.sqrt(y[10] * y[10] + y[11] * y[11] + y[12] * y[12])
            + math.sqrt(math.sqrt(a1 * a1 + a2 * a2 + a3 * a3)))
    h = math.inf if rate == 0.0 else 2.0 * math.pi / (steps_per_rotation * rate)
    reach = TRANSLATION_FRACTION * cache[12]
    speed = math.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5])
    if speed > 0.0:
        h = min(h, reach / speed)
    force = p * math.sqrt(cache[0] * cache[0] + cache[1] * cache[1] + cache[2] * cache[2])
    if force > 0.0:
        h = min(h, math.sqrt(2.0 * reach * mass / force))
    return h


@njit(cache=True, error_model="numpy")
def split_step(y, cache, h, project, l, q, flight):
    """One Strang step K(h/2) D(h) K(h/2); `cache` holds the table values at y on entry
    and at the new y on exit; with `project`, w and q are projected onto the
    carried E and L after the drift."""
    kick(y, cache, 0.5 * h, flight.mass, flight.inertia)
    y[0] += h * y[3]
    y[1] += h * y[4]
    y[2] += h * y[5]
    free_rotor(y, h, flight.inertia, l, q)
    if project:
        project_energy(y, flight.inertia)
    fill_cache(y, cache, flight)
    kick(y, cache, 0.5 * h, flight.mass, flight.inertia)


@njit(cache=True, error_model="numpy")
def _locate_crossing(y, cache, h_step, z_new, outer_radius, y_try, cache_try, l, q, flight):
    """Step length from y at which z reaches outer_radius (secant, 1e-11 relative);
    y_try holds the state there."""
    n = y.shape[0]
    z_lo, h_lo = cache[12], 0.0
    h_hi, z_hi = h_step, z_new
    h_cross = h_step
    for _ in range(30):
        h_cross = h_lo + (outer_radius - z_lo) * (h_hi - h_lo) / (z_hi - z_lo)
        for j in range(n):
            y_try[j] = y[j]
        for j in range(CACHE_SIZE):
            cache_try[j] = cache[j]
        split_step(y_try, cache_try, h_cross, True, l, q, flight)
        done, h_lo, z_lo, h_hi, z_hi = secant_bracket(h_cross, cache_try[12], outer_radius,
                                                      h_lo, z_lo, h_hi, z_hi)
        if done:
            break
    return h_cross


@njit(cache=True, error_model="numpy")
def split_segment(y, cache, fresh, t, t_stop, soft_stop, steps, max_steps, outer_radius,
                  lifted_off, steps_per_rotation, near_radius, near_steps_per_rotation,
                  flight):
    """Advance y (in place) from t towards t_stop with splitting steps.

    A step that starts inside near_radius (m) takes near_steps_per_rotation
    steps per rotation, one beyond it steps_per_rotation.

    The same contract as `dynamics.integrate_segment` (soft stop: end after the
    first step at or beyond t_stop; otherwise land on t_stop; stop at the outer
    radius, located to 1e-11, on falling back, at max_steps, on failure);
    `cache` carries the table values at y between calls (filled here when
    `fresh`). Returns (status, t, steps, lifted_off).
    """
    n = y.shape[0]
    l = np.empty(3)
    q = np.empty(4)
    y_old = np.empty(n)
    cache_old = np.empty(CACHE_SIZE)
    if fresh:
        fill_cache(y, cache, flight)
    while True:
        if t >= t_stop:
            return SEGMENT_END, t, steps, lifted_off
        if steps >= max_steps:
            return STEP_LIMIT, t, steps, lifted_off
        per_rotation = near_steps_per_rotation if cache[12] < near_radius else steps_per_rotation
        h = step_size(y, cache, per_rotation, flight.mass, flight.inertia)
        last = False
        if not soft_stop and t + h * (1.0 + 1e-9) >= t_stop:
            h = t_stop - t
            last = True
        if not (h > 0.0 and math.isfinite(h)):
            return FAILED, t, steps, lifted_off
        for j in range(n):
            y_old[j] = y[j]
        for j in range(CACHE_SIZE):
            cache_old[j] = cache[j]
        split_step(y, cache, h, last or steps % PROJECT_EVERY == 0, l, q, flight)
        z_new = cache[12]
        if not math.isfinite(z_new) or not math.isfinite(y[10] + y[11] + y[12]):
            return FAILED, t, steps, lifted_off
        if z_new >= outer_radius:
            h_cross = _locate_crossing(y_old, cache_old, h, z_new, outer_radius, y, cache, l, q,
                                       flight)
            return REACHED_OUTER, t + h_cross, steps + 1, lifted_off
        steps += 1
        t = t_stop if last else t + h
        if z_new > flight.nucleus_radius:
            lifted_off = True
        elif lifted_off and z_new < flight.nucleus_radius:
            return FELL_BACK, t, steps, lifted_off
