"""The torque-free rigid body as the averaging needs it: its invariant torus.

For given E and |L| the Euler-Poinsot motion is periodic in the body frame:
w runs along the polhode with the polhode period, while the body turns
about the fixed L. `polhode_points` samples w uniformly in time over one
period (the Jacobi elliptic solution, `jacobi`), `torus_measures` gives the
period, the mean |w| and the rotation number nu (turns about L per polhode
period, from the rate of Landau & Lifshitz section 37), `spin_onto` moves
a w onto given E and |L| by the smallest change. Compiled, plain floats and
arrays (`rotation_averaging` calls them from its kernels).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def jacobi(u, m):
    """(sn, cn, dn)(u | m) and K(m) by the arithmetic-geometric mean (Abramowitz &
    Stegun 16.4.3), 0 <= m < 1."""
    a = np.empty(12)
    c = np.empty(12)
    a[0], b, c[0] = 1.0, math.sqrt(1.0 - m), math.sqrt(m)
    n = 0
    while abs(c[n]) > 1e-16 and n < 11:
        a[n + 1] = 0.5 * (a[n] + b)
        c[n + 1] = 0.5 * (a[n] - b)
        b = math.sqrt(a[n] * b)
        n += 1
    quarter = 0.5 * math.pi / a[n]
    phi = (2.0 ** n) * a[n] * u
    for k in range(n, 0, -1):
        phi = 0.5 * (phi + math.asin(min(1.0, max(-1.0, c[k] / a[k] * math.sin(phi)))))
    sn, cn = math.sin(phi), math.cos(phi)
    dn = math.sqrt(max(1.0 - m * sn * sn, 0.0))
    return sn, cn, dn, quarter


@njit(cache=True, error_model="numpy")
def polhode_points(inertia, l, energy, sign, points):
    """Body-frame w at POLHODE_SAMPLES times uniform over one full period of the
    torque-free motion with |L| = l and energy E (the loop about the dn axis whose
    sign is `sign`); returns (period [s], short_axis_mode)."""
    i1, i2, i3 = inertia[0], inertia[1], inertia[2]
    l2 = l * l
    two_e = 2.0 * energy
    a = max(two_e * i3 - l2, 0.0)
    b = max(l2 - two_e * i1, 0.0)
    sam = l2 >= two_e * i2
    if sam:
        amp0 = math.sqrt(a / (i1 * (i3 - i1)))
        amp1 = math.sqrt(a / (i2 * (i3 - i2))) if i3 > i2 else 0.0
        amp2 = math.sqrt(b / (i3 * (i3 - i1)))
        m = (i2 - i1) * a / ((i3 - i2) * b) if (i3 > i2 and b > 0.0) else 0.0
        rate = math.sqrt((i3 - i2) * b / (i1 * i2 * i3))
    else:
        amp0 = math.sqrt(a / (i1 * (i3 - i1)))
        amp1 = math.sqrt(b / (i2 * (i2 - i1))) if i2 > i1 else 0.0
        amp2 = math.sqrt(b / (i3 * (i3 - i1)))
        m = (i3 - i2) * b / ((i2 - i1) * a) if (i2 > i1 and a > 0.0) else 0.0
        rate = math.sqrt((i2 - i1) * a / (i1 * i2 * i3))
    m = min(max(m, 0.0), 1.0 - 1e-15)
    _, _, _, quarter = jacobi(0.0, m)
    n = points.shape[0]
    for j in range(n):
        sn, cn, dn, _ = jacobi((j + 0.5) * 4.0 * quarter / n, m)
        points[j, 1] = amp1 * sn
        if sam:
            points[j, 0], points[j, 2] = amp0 * cn, sign * amp2 * dn
        else:
            points[j, 0], points[j, 2] = sign * amp0 * dn, amp2 * cn
    period = 4.0 * quarter / rate if rate > 0.0 else math.inf
    return period, sam


@njit(cache=True, error_model="numpy")
def precession_angles(count):
    """(count, 2): cos and sin of count angles uniform over a turn (midpoints)."""
    angles = np.empty((count, 2))
    for k in range(count):
        phi = 2.0 * math.pi * (k + 0.5) / count
        angles[k, 0], angles[k, 1] = math.cos(phi), math.sin(phi)
    return angles


@njit(cache=True, inline="always", error_model="numpy")
def perpendicular(nx, ny, nz):
    """A unit vector perpendicular to the unit vector n."""
    if abs(nx) <= abs(ny) and abs(nx) <= abs(nz):
        ax, ay, az = 0.0, -nz, ny
    elif abs(ny) <= abs(nz):
        ax, ay, az = nz, 0.0, -nx
    else:
        ax, ay, az = -ny, nx, 0.0
    s = 1.0 / math.sqrt(ax * ax + ay * ay + az * az)
    return ax * s, ay * s, az * s


@njit(cache=True, error_model="numpy")
def torus_measures(s, sign, points, inertia, info):
    """The torque-free motion of s's E and |L|, no table: its polhode points into
    points, and info[1:6] (see `averaged_rates`)."""
    l = math.sqrt(s[6] * s[6] + s[7] * s[7] + s[8] * s[8])
    period, sam = polhode_points(inertia, l, s[9], sign, points)
    w_sum, precession = 0.0, 0.0
    ia, ib = (0, 1) if sam else (1, 2)          # the axes other than the dn axis
    for j in range(points.shape[0]):
        w0, w1, w2 = points[j, 0], points[j, 1], points[j, 2]
        w_sum += math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
        wa, wb = points[j, ia], points[j, ib]
        den = (inertia[ia] * wa) ** 2 + (inertia[ib] * wb) ** 2
        if den > 0.0:       # the rate of the body about L (Landau & Lifshitz section 37)
            precession += l * (inertia[ia] * wa * wa + inertia[ib] * wb * wb) / den
    info[1] = abs(l * l - 2.0 * s[9] * inertia[1]) / (l * l)
    info[2] = period
    info[3] = w_sum / points.shape[0]
    info[4] = 1.0 if sam else 0.0
    info[5] = precession / points.shape[0] * period / (2.0 * math.pi)    # turns about L per period


@njit(cache=True, error_model="numpy")
def dn_sign(y, inertia):
    """Which loop of the polhode y's spin is on: the sign of w about the axis the
    body turns about (3 in short-axis mode, 1 in long-axis mode)."""
    l2 = (inertia[0] * y[10]) ** 2 + (inertia[1] * y[11]) ** 2 + (inertia[2] * y[12]) ** 2
    two_e = inertia[0] * y[10] ** 2 + inertia[1] * y[11] ** 2 + inertia[2] * y[12] ** 2
    w = y[12] if l2 >= two_e * inertia[1] else y[10]
    return 1.0 if w >= 0.0 else -1.0


@njit(cache=True, error_model="numpy")
def spin_onto(w, inertia, l, energy):
    """Move body-frame w (in place) onto |I w| = l, w . I w / 2 = energy by the
    smallest change (Newton on the two constraints); False if it does not converge."""
    i1, i2, i3 = inertia[0], inertia[1], inertia[2]
    for _ in range(30):
        g1 = (i1 * w[0]) ** 2 + (i2 * w[1]) ** 2 + (i3 * w[2]) ** 2 - l * l
        g2 = i1 * w[0] ** 2 + i2 * w[1] ** 2 + i3 * w[2] ** 2 - 2.0 * energy
        if abs(g1) <= 1e-13 * l * l and abs(g2) <= 1e-13 * energy:
            return True
        a0, a1, a2 = 2.0 * i1 * i1 * w[0], 2.0 * i2 * i2 * w[1], 2.0 * i3 * i3 * w[2]
        b0, b1, b2 = 2.0 * i1 * w[0], 2.0 * i2 * w[1], 2.0 * i3 * w[2]
        aa = a0 * a0 + a1 * a1 + a2 * a2
        ab = a0 * b0 + a1 * b1 + a2 * b2
        bb = b0 * b0 + b1 * b1 + b2 * b2
        det = aa * bb - ab * ab
        if not det > 1e-20 * aa * bb:
            return False
        x = (bb * g1 - ab * g2) / det
        v = (aa * g2 - ab * g1) / det
        w[0] -= x * a0 + v * b0
        w[1] -= x * a1 + v * b1
        w[2] -= x * a2 + v * b2
    return False
