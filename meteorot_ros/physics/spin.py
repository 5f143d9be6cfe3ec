"""Final spin-state analysis (physics spec section 7).

From the principal moments, the body-frame angular velocity and the attitude:
angular momentum L (comet frame), rotational energy E, dynamic inertia
Id = |L|^2 / (2E), the rotation mode (LAM if Id < I2, SAM if Id > I2,
principal-axis rotation when Id is within a tolerance of I1 or I3) and the
tumbling angle: the time-mean angle between L and w over the torque-free
(Euler-Poinsot) motion that follows, computed from the closed-form solution
with Jacobi elliptic functions (Landau & Lifshitz, Mechanics, section 37).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ellipj, ellipk

from . import fixed_order
from .errors import PhysicsInputError
from .final_state import RotationMode, angle_between_deg

PRINCIPAL_TOLERANCE = 1e-6     # |Id - I1| / I1 (or I3) below which rotation is principal
# midpoint samples over a quarter nutation period: the integrand is smooth and
# periodic, so 256 agree with 65,536 to 3e-9 deg even 1e-9 from the separatrix
# (4,096 cost 2 ms of a 13 ms 10 cm ejection)
TUMBLING_SAMPLES = 256


def rotate(q_xyzw, vector) -> np.ndarray:
    """Rotate a body-frame vector into the comet frame by q = (x, y, z, w).

    v + w t + u x t with t = 2 u x v, written out on floats: the same
    products and sums, in the same order, as numpy's cross product (so the
    same bits), at a tenth of its cost for one 3-vector (it runs for every
    published sample)."""
    x, y, z, w = (float(c) for c in q_xyzw)
    vx, vy, vz = (float(c) for c in vector)
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.array([vx + w * tx + (y * tz - z * ty),
                     vy + w * ty + (z * tx - x * tz),
                     vz + w * tz + (x * ty - y * tx)])


def quaternion_multiply(a_xyzw, b_xyzw) -> np.ndarray:
    """The Hamilton product a (x) b of two (x, y, z, w) quaternions: rotate by b, then a."""
    ax, ay, az, aw = (float(v) for v in a_xyzw)
    bx, by, bz, bw = (float(v) for v in b_xyzw)
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def conjugate(q_xyzw) -> np.ndarray:
    """The inverse rotation of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q_xyzw)
    return np.array([-x, -y, -z, w])


def release_rotation(direction) -> np.ndarray:
    """The unit quaternion (x, y, z, w) turning +x onto the unit vector `direction`.

    The flight is integrated along +x (physics spec section 1: the gas flow
    is radial, so any release point is a rotation of this one); a meteoroid
    released at `direction` flies this flight turned by this rotation. Of
    all rotations taking +x onto d it is the shortest arc, about the axis
    x cross d = (0, -d_z, d_y) by the angle acos(d_x): that fixes the roll
    about the radial (the flight's y, z axes are the comet frame's y, z
    turned with it). Defined for every d but -x; release directions lie on
    the sunlit hemisphere d_x > 0.
    """
    dx, dy, dz = (float(v) for v in direction)
    q = np.array([0.0, -dz, dy, 1.0 + dx])
    norm = fixed_order.norm(q)
    if not norm > 1e-12:
        raise PhysicsInputError(f"release direction {direction!r}: no rotation from +x "
                                f"(zero or -x)")
    return q / norm


def classify(inertia, dynamic_inertia: float, tolerance: float = PRINCIPAL_TOLERANCE) -> RotationMode:
    i1, i2, i3 = (float(v) for v in inertia)
    if not math.isfinite(dynamic_inertia):
        return RotationMode.NONE
    if abs(dynamic_inertia - i1) <= tolerance * i1:
        return RotationMode.PRINCIPAL_LONG
    if abs(dynamic_inertia - i3) <= tolerance * i3:
        return RotationMode.PRINCIPAL_SHORT
    return RotationMode.LAM if dynamic_inertia < i2 else RotationMode.SAM


def torque_free_amplitudes(inertia, angular_momentum: float, energy: float):
    """Euler-Poinsot solution: (amplitudes (3,), which component is dn, k^2, K(k)).

    In SAM (L^2 > 2 E I2) w = (A1 cn, A2 sn, A3 dn)(tau); in LAM the roles of
    axes 1 and 3 swap: w = (A1 dn, A2 sn, A3 cn)(tau). Time enters only through
    tau = lambda t, so a time mean is a mean over tau in [0, K(k)).
    """
    i1, i2, i3 = (float(v) for v in inertia)
    l2 = angular_momentum * angular_momentum
    two_e = 2.0 * energy
    a = max(two_e * i3 - l2, 0.0)       # >= 0: L^2 <= 2 E I3
    b = max(l2 - two_e * i1, 0.0)       # >= 0: L^2 >= 2 E I1
    if l2 >= two_e * i2:                # SAM: rotation about the short (I3) axis
        amplitudes = np.array([math.sqrt(a / (i1 * (i3 - i1))),
                               math.sqrt(a / (i2 * (i3 - i2))) if i3 > i2 else 0.0,
                               math.sqrt(b / (i3 * (i3 - i1)))])
        m = (i2 - i1) * a / ((i3 - i2) * b) if (i3 > i2 and b > 0.0) else 0.0
        dn_axis = 2
    else:                               # LAM: rotation about the long (I1) axis
        amplitudes = np.array([math.sqrt(a / (i1 * (i3 - i1))),
                               math.sqrt(b / (i2 * (i2 - i1))) if i2 > i1 else 0.0,
                               math.sqrt(b / (i3 * (i3 - i1)))])
        m = (i3 - i2) * b / ((i2 - i1) * a) if (i2 > i1 and a > 0.0) else 0.0
        dn_axis = 0
    m = min(max(m, 0.0), 1.0 - 1e-15)   # the separatrix itself has an infinite period
    return amplitudes, dn_axis, m, float(ellipk(m))


def polhode(inertia, angular_momentum: float, energy: float, samples: int):
    """Body-frame w at `samples` times uniform over a quarter period of the
    torque-free motion (midpoints), and which component is the dn one (the
    axis the body turns about: 2 in SAM, 0 in LAM)."""
    amplitudes, dn_axis, m, quarter = torque_free_amplitudes(inertia, angular_momentum, energy)
    tau = (np.arange(samples) + 0.5) * (quarter / samples)
    sn, cn, dn, _ = ellipj(tau, m)
    components = np.empty((samples, 3))
    components[:, 1] = amplitudes[1] * sn
    components[:, dn_axis] = amplitudes[dn_axis] * dn
    components[:, 2 - dn_axis] = amplitudes[2 - dn_axis] * cn
    return components, dn_axis


def mean_tumbling_angle(inertia, w_body, samples: int = TUMBLING_SAMPLES) -> float:
    """Time-mean angle between L and w over the torque-free motion [deg]."""
    inertia = np.asarray(inertia, dtype=float)
    w = np.asarray(w_body, dtype=float)
    l_body = inertia * w
    l = fixed_order.norm(l_body)
    energy = 0.5 * fixed_order.dot(w, l_body)
    if l == 0.0 or energy == 0.0:
        return math.nan
    components, _ = polhode(inertia, l, energy, samples)
    lw = components * inertia
    cos = np.sum(lw * components, axis=1) / (
        fixed_order.row_norms(lw) * fixed_order.row_norms(components))
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).mean())


@dataclass(frozen=True)
class SpinState:
    angular_momentum: np.ndarray     # L in the comet frame
    rotational_energy: float
    dynamic_inertia: float
    mode: RotationMode
    tumbling_angle: float            # deg
    l_flow_angle: float              # deg
    spin_frequency: float            # Hz


def spin_state(inertia, w_body, attitude_xyzw, flow_direction,
               tolerance: float = PRINCIPAL_TOLERANCE) -> SpinState:
    """Every rotational quantity of section 7 from the final (I, w, q, e)."""
    inertia = np.asarray(inertia, dtype=float)
    w = np.asarray(w_body, dtype=float)
    l_body = inertia * w
    energy = 0.5 * fixed_order.dot(w, l_body)
    l_comet = rotate(attitude_xyzw, l_body)
    l_norm = fixed_order.norm(l_body)
    if energy > 0.0:
        dynamic_inertia = l_norm * l_norm / (2.0 * energy)
        mode = classify(inertia, dynamic_inertia, tolerance)
        if mode in (RotationMode.PRINCIPAL_LONG, RotationMode.PRINCIPAL_SHORT):
            tumbling = 0.0
        else:
            tumbling = mean_tumbling_angle(inertia, w)
    else:
        dynamic_inertia, mode, tumbling = math.nan, RotationMode.NONE, math.nan
    return SpinState(
        angular_momentum=l_comet,
        rotational_energy=energy,
        dynamic_inertia=dynamic_inertia,
        mode=mode,
        tumbling_angle=tumbling,
        l_flow_angle=angle_between_deg(l_comet, flow_direction),
        spin_frequency=fixed_order.norm(w) / (2.0 * math.pi),
    )
