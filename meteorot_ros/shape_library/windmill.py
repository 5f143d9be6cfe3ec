"""Windmill asymmetry: the part of a shape's gas torque that survives its rotation.

Meteoroids leave the nucleus spinning about an axis perpendicular to the
gas flow (the median angle between L and the flow is 90 deg, in the paper
and here). A body turning about a body axis a that is perpendicular to the
flow sees the flow direction sweep the great circle perpendicular to a; the
torque across a averages out over a turn (the pitching torque of an
elongated body changes sign), and what is left along a keeps spinning it
up, like a paddle wheel. So |M| / (|F| D) (`sets.asymmetry`) measures mostly
elongation, while this module measures what drives the spin-up.

For principal axis k of the unit-size body (D = 1 m, density 1 kg m^-3, so
that I_k is the dimensionless moment of inertia I_k / (rho_m D^5)), the mean
over the azimuth phi of the axial torque per unit rho u^2 D^3 for flows e(phi)
perpendicular to it, divided by I_k, is the mean angular acceleration in
units of rho u^2 / (rho_m D^2):

    alpha_k = < M(e(phi)) . a_k >_phi / I_k

The windmill asymmetry is W = sqrt( (alpha_1^2 + alpha_2^2 + alpha_3^2) / 3 ),
computed from direct facet sums (`drag.tabulate`, with or without
self-shadowing), not from the interpolated table. A sphere, a centred box and
a triaxial ellipsoid have W = 0 by symmetry; a propeller-like body does not.
In the first round of the shape library (v1, 120 meteoroids per size at
M2002-050 diffuse), W ranked the shapes' median spin frequencies with a
Spearman coefficient of 0.65 (p < 1e-4), better than the same average over
all flow directions (0.55) or |M| / (|F| D); the study's value is in the
README ("Shape library").
"""

from __future__ import annotations

import math

import numpy as np

from meteorot_ros.physics.body import Body

WINDMILL_AZIMUTHS = 72        # flow directions per great circle (trapezoid rule)


def circle_directions(axis: int, azimuths: int = WINDMILL_AZIMUTHS) -> np.ndarray:
    """(azimuths, 3) unit flow directions perpendicular to body axis `axis`."""
    if axis not in (0, 1, 2):
        raise ValueError(f"axis must be 0, 1 or 2, got {axis!r}")
    if not (isinstance(azimuths, (int, np.integer)) and azimuths >= 4):
        raise ValueError(f"azimuths must be an integer >= 4, got {azimuths!r}")
    phi = 2.0 * math.pi * np.arange(int(azimuths)) / int(azimuths)
    out = np.zeros((int(azimuths), 3))
    out[:, (axis + 1) % 3] = np.cos(phi)
    out[:, (axis + 2) % 3] = np.sin(phi)
    return out


def axial_accelerations(body: Body, shadowing: bool = True,
                        azimuths: int = WINDMILL_AZIMUTHS) -> dict[str, np.ndarray]:
    """{interaction: (alpha_1, alpha_2, alpha_3)}; one ray casting serves both."""
    from meteorot_ros.physics.drag import INTERACTION_COLUMNS, tabulate
    unit = body.at_unit_size()
    inertia = unit.inertia / unit.density            # I_k / (rho_m D^5)
    directions = np.concatenate([circle_directions(k, azimuths) for k in range(3)])
    rows = tabulate(unit, directions, shadowing).reshape(3, int(azimuths), 12)
    out = {}
    for name, column in INTERACTION_COLUMNS.items():
        torque = np.array([rows[k, :, column + 3 + k].mean() for k in range(3)])
        out[name] = torque / inertia
    return out


def windmill_asymmetries(body: Body, shadowing: bool = True,
                         azimuths: int = WINDMILL_AZIMUTHS) -> dict[str, float]:
    """{interaction: W}, in units of rho u^2 / (rho_m D^2)."""
    return {name: float(math.sqrt(np.mean(alpha ** 2)))
            for name, alpha in axial_accelerations(body, shadowing, azimuths).items()}
