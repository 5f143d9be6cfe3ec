"""The rotation-averaged far field: the slow state only, where the torque is weak.

Far from the nucleus the gas torque changes a meteoroid's spin by a tiny
fraction per rotation, yet the full equations (`splitting`) still resolve
every one of the 10^4-10^5 rotations of a 1 mm flight. Here only the slow
state s = (r, v, L, E) is followed -- comet-frame position, velocity and
angular momentum L, rotational energy E, 10 floats -- with the gas force
and torque averaged over the torque-free (Euler-Poinsot) motion that E and
|L| define:

    dr/dt = v,  dv/dt = <F> / m - G Mc r / |r|^3,  dL/dt = <M>,  dE/dt = <w . M_body>

The average is a double quadrature over the invariant torus of the free
rigid body: POLHODE_SAMPLES points uniform in time over one period of the
polhode (body-frame w from the Jacobi elliptic solution, `polhode_points`)
times PRECESSION_SAMPLES angles of the body about L. For every point the
body-frame flow direction is d = cos(theta) n + sin(theta) a(phi), with n
= I w / |L| and theta the angle between L and the flow direction e; the
body-frame force and torque (the direction table, as in every kernel) are
turned into the comet frame by the rotation taking (n, a, n x a) onto
(L/|L|, e_perp, L/|L| x e_perp). This is the averaging of Benson &
Scheeres (arXiv 2210.13380) with the direction table in place of their
Fourier series of the illumination, taken by quadrature.

The slow equations are stepped with the classical RK4, step h at most
`step_fraction` of each slow time scale (z / |v|, |L| / |dL/dt|,
E / |dE/dt|, |v| / |dv/dt|). The averaging holds while the motion is
close to torque-free over one period of the fast motion; `holds` checks
the two measured conditions before every step (limits = impulse limit,
separatrix factor, resonance order):

- impulse: eps = |M|_max T_fast / |L| < the impulse limit (`switch_impulse`),
  where |M|_max is the largest torque over the torus and T_fast the longest
  of the spin period 2 pi / <|w|>, the polhode period and, near a resonance
  between spin and precession, the period of the resonant phase: the
  relative change of L one fast period can make;
- separatrix: delta = |L^2 - 2 E I2| / L^2 > the separatrix factor * |M|_max
  T_polhode / |L|, the distance from the separatrix between long- and
  short-axis modes in (E, |L|), against what one polhode period can change
  it by (near the separatrix the polhode period diverges and the two modes'
  averages differ).

Where either fails the flight goes back to the full equations
(`reconstruct`: a body-frame w and attitude with exactly the slow state's
E and L, on the polhode of the state that entered the averaging), and comes
back when both hold again (`averaging_leg`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .drag import table_lookup
from .dynamics import (FAILED, FELL_BACK, REACHED_OUTER, SEGMENT_END, STEP_LIMIT, body_wrench,
                       gas_state, secant_bracket)
from .splitting import body_to_comet, quaternion_product, set_attitude
from .torque_free import (dn_sign, perpendicular, polhode_points, precession_angles, spin_onto,
                          torus_measures)

POLHODE_SAMPLES = 24        # time-uniform points over one polhode period
PRECESSION_SAMPLES = 16     # angles of the body about L
SLOW_SIZE = 10              # r, v, L (comet frame), E
LEFT_AVERAGING = 5          # a segment status: a switch condition failed, full equations next
INFO_SIZE = 6               # |M|_max / |L|, delta, polhode period, <|w|>, short-axis mode, nu
RATES_SIZE = SLOW_SIZE
_LOADED = []                # [True] once `compile_kernels` has loaded the kernels


@njit(cache=True, error_model="numpy")
def averaged_rates(s, sign, points, angles, flight, rates, info):
    """ds/dt of the slow state s (RATES_SIZE) and what the switch conditions
    (`switch_impulse`, `holds`) are made of into info: the largest torque over
    the torus over |L| [1/s], delta, the polhode period [s], the mean |w|, 1 if
    the mode is short-axis else 0, the rotation number nu. points
    (n, 3) receives the polhode points, angles (k, 2) holds the cosines and sines
    of the precession angles (`precession_angles`)."""
    inertia = flight.inertia
    rx, ry, rz = s[0], s[1], s[2]
    z = math.sqrt(rx * rx + ry * ry + rz * rz)
    ex, ey, ez = rx / z, ry / z, rz / z
    rho, vg = gas_state(z, flight)
    u = vg - (s[3] * ex + s[4] * ey + s[5] * ez)
    p = rho * u * u if u > 0.0 else 0.0
    l = math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8])
    lx, ly, lz = s[6] / l, s[7] / l, s[8] / l
    cos_t = lx * ex + ly * ey + lz * ez
    px, py, pz = ex - cos_t * lx, ey - cos_t * ly, ez - cos_t * lz
    sin_t = math.sqrt(px * px + py * py + pz * pz)
    if sin_t > 1e-12:
        px, py, pz = px / sin_t, py / sin_t, pz / sin_t
    else:
        px, py, pz = perpendicular(lx, ly, lz)
    qx, qy, qz = ly * pz - lz * py, lz * px - lx * pz, lx * py - ly * px     # L x e_perp
    torus_measures(s, sign, points, inertia, info)
    s2 = flight.size * flight.size
    s3 = s2 * flight.size
    f = np.zeros(3)       # (along L, e_perp, L x e_perp)
    mt = np.zeros(3)
    e_dot, m_max = 0.0, 0.0
    n_phi = angles.shape[0]
    for j in range(points.shape[0]):
        w0, w1, w2 = points[j, 0], points[j, 1], points[j, 2]
        nx, ny, nz = inertia[0] * w0 / l, inertia[1] * w1 / l, inertia[2] * w2 / l
        ax, ay, az = perpendicular(nx, ny, nz)
        bx, by, bz = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax
        for k in range(n_phi):
            c, sn = angles[k, 0], angles[k, 1]
            gx, gy, gz = c * ax + sn * bx, c * ay + sn * by, c * az + sn * bz       # a(phi)
            hx, hy, hz = ny * gz - nz * gy, nz * gx - nx * gz, nx * gy - ny * gx    # n x a
            co = table_lookup(flight.table, cos_t * nx + sin_t * gx, cos_t * ny + sin_t * gy,
                              cos_t * nz + sin_t * gz, flight.column)
            f[0] += nx * co[0] + ny * co[1] + nz * co[2]
            f[1] += gx * co[0] + gy * co[1] + gz * co[2]
            f[2] += hx * co[0] + hy * co[1] + hz * co[2]
            mt[0] += nx * co[3] + ny * co[4] + nz * co[5]
            mt[1] += gx * co[3] + gy * co[4] + gz * co[5]
            mt[2] += hx * co[3] + hy * co[4] + hz * co[5]
            e_dot += w0 * co[3] + w1 * co[4] + w2 * co[5]
            m_max = max(m_max, co[3] * co[3] + co[4] * co[4] + co[5] * co[5])
    count = points.shape[0] * n_phi
    fs, ms = p * s2 / count, p * s3 / count
    g = flight.mu / (z * z * z)
    for k in range(3):
        rates[k] = s[3 + k]
    rates[3] = fs * (f[0] * lx + f[1] * px + f[2] * qx) / flight.mass - g * rx
    rates[4] = fs * (f[0] * ly + f[1] * py + f[2] * qy) / flight.mass - g * ry
    rates[5] = fs * (f[0] * lz + f[1] * pz + f[2] * qz) / flight.mass - g * rz
    rates[6] = ms * (mt[0] * lx + mt[1] * px + mt[2] * qx)
    rates[7] = ms * (mt[0] * ly + mt[1] * py + mt[2] * qy)
    rates[8] = ms * (mt[0] * lz + mt[1] * pz + mt[2] * qz)
    rates[9] = ms * e_dot
    info[0] = p * s3 * math.sqrt(m_max) / l


@njit(cache=True, error_model="numpy")
def slow_state(y, s):
    """The slow state (r, v, carried L, carried E) of a full state y."""
    for k in range(6):
        s[k] = y[k]
    for k in range(3):
        s[6 + k] = y[14 + k]
    s[9] = y[13]


@njit(cache=True, error_model="numpy")
def switch_impulse(info, resonance_order):
    """eps = |M|_max T_fast / |L|: T_fast the longest of the spin period, the
    polhode period and, near a resonance nu ~ j / k (k <= resonance_order), the
    period / |k nu - j| of the resonant phase, over which alone the torus
    average is reached."""
    nu = info[5]
    detuning = 1.0
    for k in range(1, resonance_order + 1):
        detuning = min(detuning, abs(k * nu - round(k * nu)))
    t_fast = max(2.0 * math.pi / info[3], info[2] / max(detuning, 1e-12))
    return info[0] * t_fast


@njit(cache=True, error_model="numpy")
def holds(info, limits):
    """Both switch conditions on the measures of `averaged_rates`; limits =
    (impulse limit, separatrix factor, resonance order)."""
    return (switch_impulse(info, int(limits[2])) < limits[0]
            and info[1] > limits[1] * info[0] * info[2])


@njit(cache=True, error_model="numpy")
def reconstruct(y, s, sign, points, inertia):
    """A full state y with s's r, v, E and L: w moved onto s's E and |L| from where it
    is (the polhode point of the state that entered the averaging), or, if that
    fails, the first `polhode_points` point; the attitude turned so that
    R(q) I w = L; the carried integrals set to s's."""
    for k in range(6):
        y[k] = s[k]
    y[13] = s[9]
    for k in range(3):
        y[14 + k] = s[6 + k]
    l = math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8])
    w = y[10:13].copy()
    if not spin_onto(w, inertia, l, s[9]):
        polhode_points(inertia, l, s[9], sign, points)
        w[:] = points[0]
    y[10], y[11], y[12] = w[0], w[1], w[2]
    ux, uy, uz = body_to_comet(y[6], y[7], y[8], y[9], inertia[0] * w[0], inertia[1] * w[1],
                         inertia[2] * w[2])
    u = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / u, uy / u, uz / u
    lx, ly, lz = s[6] / l, s[7] / l, s[8] / l
    # p: the rotation taking u onto L/|L| (comet frame); q <- p (x) q
    p0 = 1.0 + ux * lx + uy * ly + uz * lz
    p1, p2, p3 = uy * lz - uz * ly, uz * lx - ux * lz, ux * ly - uy * lx
    if p0 < 1e-12:
        p0, (p1, p2, p3) = 0.0, perpendicular(ux, uy, uz)
    norm = math.sqrt(p0 * p0 + p1 * p1 + p2 * p2 + p3 * p3)
    p0, p1, p2, p3 = p0 / norm, p1 / norm, p2 / norm, p3 / norm
    r0, r1, r2, r3 = quaternion_product(p0, p1, p2, p3, y[6], y[7], y[8], y[9])
    set_attitude(y, r0, r1, r2, r3)


@njit(cache=True, error_model="numpy")
def _rk4(s, h, k1, sign, points, angles, flight, out, k, scratch, info):
    """The classical RK4 step of the slow equations from s (k1 = rates at s) into out."""
    n = s.shape[0]
    for j in range(n):
        scratch[j] = s[j] + 0.5 * h * k1[j]
        out[j] = s[j] + h * k1[j] / 6.0
    averaged_rates(scratch, sign, points, angles, flight, k, info)
    for j in range(n):
        scratch[j] = s[j] + 0.5 * h * k[j]
        out[j] += h * k[j] / 3.0
    averaged_rates(scratch, sign, points, angles, flight, k, info)
    for j in range(n):
        scratch[j] = s[j] + h * k[j]
        out[j] += h * k[j] / 3.0
    averaged_rates(scratch, sign, points, angles, flight, k, info)
    for j in range(n):
        out[j] += h * k[j] / 6.0


@njit(cache=True, inline="always", error_model="numpy")
def _norm3(a, i):
    return math.sqrt(a[i] * a[i] + a[i + 1] * a[i + 1] + a[i + 2] * a[i + 2])


@njit(cache=True, error_model="numpy")
def macro_step(s, k1, step_fraction):
    """step_fraction of the shortest slow time scale: z / |v|, |v| / |dv/dt|,
    |L| / |dL/dt|, E / |dE/dt|."""
    scale = _norm3(s, 0) / max(_norm3(s, 3), 1e-300)
    for value, rate in ((_norm3(s, 3), _norm3(k1, 3)), (_norm3(s, 6), _norm3(k1, 6)),
                        (abs(s[9]), abs(k1[9]))):
        if rate > 0.0:
            scale = min(scale, value / rate)
    return step_fraction * scale


@njit(cache=True, error_model="numpy")
def entry_impulse(y, limits, flight):
    """An estimate of the switch impulse at the full state y, without the torus
    quadrature: `switch_impulse` with y's own torque in place of the largest
    over the torus (one table lookup); and the same without the resonances.
    (inf, inf) where there is no spin, (inf, estimate) where the separatrix
    condition fails on that estimate already."""
    if not (y[13] > 0.0):
        return math.inf, math.inf
    s = np.empty(SLOW_SIZE)
    slow_state(y, s)
    l = _norm3(s, 6)
    if not l > 0.0:
        return math.inf, math.inf
    info = np.empty(INFO_SIZE)
    torus_measures(s, dn_sign(y, flight.inertia), np.empty((POLHODE_SAMPLES, 3)),
                   flight.inertia, info)
    wrench = np.empty(6)
    body_wrench(y, flight, wrench)
    info[0] = math.sqrt(wrench[3] ** 2 + wrench[4] ** 2 + wrench[5] ** 2) / l
    plain = switch_impulse(info, 0)
    if not info[1] > limits[1] * info[0] * info[2]:
        return math.inf, plain
    return switch_impulse(info, int(limits[2])), plain


@njit(cache=True, error_model="numpy")
def entry_holds(y, limits, flight):
    """Whether the switch conditions hold at the full state y (one averaged evaluation)."""
    if not (y[13] > 0.0):
        return False
    s = np.empty(SLOW_SIZE)
    slow_state(y, s)
    if not _norm3(s, 6) > 0.0:
        return False
    rates = np.empty(RATES_SIZE)
    info = np.empty(INFO_SIZE)
    points = np.empty((POLHODE_SAMPLES, 3))
    averaged_rates(s, dn_sign(y, flight.inertia), points, precession_angles(PRECESSION_SAMPLES),
                   flight, rates, info)
    return holds(info, limits)


@njit(cache=True, error_model="numpy")
def averaged_segment(y, t, t_stop, soft_stop, steps, max_steps, outer_radius, step_fraction,
                     limits, flight, record):
    """Advance the full state y (in place) from t with the rotation-averaged slow
    equations while the switch conditions hold.

    The contract of `splitting.split_segment` (soft or hard stop at t_stop,
    the outer radius located to 1e-11, FELL_BACK, STEP_LIMIT at max_steps
    macro steps, FAILED), plus LEFT_AVERAGING when a condition fails before a
    step (or the mode has changed): y then holds the `reconstruct`ed full state
    to go on from. record accumulates (macro steps, averaged time, rotations
    not resolved: the sum of <|w|> h / 2 pi). Returns (status, t, steps).
    """
    s = np.empty(SLOW_SIZE)
    slow_state(y, s)
    sign = dn_sign(y, flight.inertia)
    points = np.empty((POLHODE_SAMPLES, 3))
    angles = precession_angles(PRECESSION_SAMPLES)
    k1 = np.empty(RATES_SIZE)
    k = np.empty(RATES_SIZE)
    s_new = np.empty(SLOW_SIZE)
    scratch = np.empty(SLOW_SIZE)
    info = np.empty(INFO_SIZE)
    mode = -1.0
    status = SEGMENT_END
    while True:
        if t >= t_stop:
            break
        if steps >= max_steps:
            status = STEP_LIMIT
            break
        averaged_rates(s, sign, points, angles, flight, k1, info)
        if mode < 0.0:
            mode = info[4]
        if not holds(info, limits) or info[4] != mode:
            status = LEFT_AVERAGING
            break
        w_mean = info[3]
        h = macro_step(s, k1, step_fraction)
        last = False
        if not soft_stop and t + h * (1.0 + 1e-9) >= t_stop:
            h = t_stop - t
            last = True
        if not (h > 0.0 and math.isfinite(h)):
            status = FAILED
            break
        _rk4(s, h, k1, sign, points, angles, flight, s_new, k, scratch, info)
        z_new = _norm3(s_new, 0)
        if not (math.isfinite(z_new) and math.isfinite(s_new[9]) and s_new[9] > 0.0):
            status = FAILED
            break
        if z_new >= outer_radius:
            z_lo, h_lo, h_hi, z_hi = _norm3(s, 0), 0.0, h, z_new
            h_cross = h
            for _ in range(30):
                h_cross = h_lo + (outer_radius - z_lo) * (h_hi - h_lo) / (z_hi - z_lo)
                _rk4(s, h_cross, k1, sign, points, angles, flight, s_new, k, scratch, info)
                done, h_lo, z_lo, h_hi, z_hi = secant_bracket(h_cross, _norm3(s_new, 0),
                                                              outer_radius, h_lo, z_lo, h_hi,
                                                              z_hi)
                if done:
                    break
            s[:] = s_new
            t += h_cross
            steps += 1
            _account(record, h_cross, w_mean)
            status = REACHED_OUTER
            break
        s[:] = s_new
        t = t_stop if last else t + h
        steps += 1
        _account(record, h, w_mean)
        if z_new < flight.nucleus_radius:
            status = FELL_BACK
            break
    reconstruct(y, s, sign, points, flight.inertia)
    return status, t, steps


@njit(cache=True, inline="always", error_model="numpy")
def _account(record, h, w_mean):
    record[0] += 1.0
    record[1] += h
    record[2] += w_mean * h / (2.0 * math.pi)


def compile_kernels(flight) -> None:
    """Load (or compile) this module's kernels for `flight`'s record types: numba
    compiles a kernel with all it calls on its first call, so a segment that ends
    at once is enough. AveragingLeg calls it before a flight, so that a
    campaign's warm-up flight (which never gets far enough out to average) leaves
    the kernels in numba's disk cache for its workers; once per process (every
    flight's record has the same numba type)."""
    if _LOADED:
        return
    y = np.zeros(17)
    y[0], y[3], y[6] = 2.0 * flight.nucleus_radius, 1.0, 1.0
    y[10:13] = 0.1, 0.2, 0.3
    inertia = flight.inertia
    y[13] = 0.5 * float(np.sum(inertia * y[10:13] ** 2))
    y[14:17] = inertia * y[10:13]
    limits = np.array([1.0, 1.0, 1.0])
    entry_impulse(y, limits, flight)
    entry_holds(y, limits, flight)
    averaged_segment(y, 0.0, 0.0, True, 0, 1, 3.0 * flight.nucleus_radius, 0.05, limits,
                     flight, np.zeros(3))
    _LOADED.append(True)
