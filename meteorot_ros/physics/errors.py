"""The exceptions of the physics package.

``PhysicsInputError`` (a ValueError) for an input that the physics refuses:
an unknown gas model, interaction, comet preset or integrator method; a gas
model, comet, integrator setting, attitude, flow direction, release
direction or heliocentric distance outside what it allows. Its message is
one line that names the value and what is allowed. A mesh that cannot be a
meteoroid is a ``body.MeshError`` (also a ValueError); so is a size or
density that `body_from_mesh` refuses (body.py's own ValueError: the table
digest covers body.py, see table_digest.py). Any other exception out of the
physics is a fault of the code, not of its input.
"""

from __future__ import annotations

__all__ = ["PhysicsInputError"]


class PhysicsInputError(ValueError):
    """An input the physics refuses; the message names the value and what is allowed."""
