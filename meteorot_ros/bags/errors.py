"""The exceptions of the bag package.

``BagError`` (a ValueError) for bad input or a file that is not a bag;
``BagClosedError`` (a RuntimeError) for using a BagWriter after close().
"""

from __future__ import annotations

__all__ = ["BagClosedError", "BagError"]


class BagError(ValueError):
    """Bad input to the bag writer/reader, or a file that is not a bag."""


class BagClosedError(RuntimeError):
    """write()/add_topic() on a closed BagWriter."""
