"""The exceptions of the bag package.

``BagError`` (a ValueError) for bad input or a file that is not a bag;
``IncompleteBagError`` (a BagError) for a bag that is cut short or whose
metadata.yaml is missing or disagrees with its files (its message is one
line: what is missing, how many messages can be read, how to repair it);
``BagWriteError`` (an OSError) for a write that failed while recording (a
full disk): the recording has stopped, the message names the path, the
error and the messages written; ``BagClosedError`` (a RuntimeError) for
using a BagWriter after close().
"""

from __future__ import annotations

__all__ = ["BagClosedError", "BagError", "BagWriteError", "IncompleteBagError"]


class BagError(ValueError):
    """Bad input to the bag writer/reader, or a file that is not a bag."""


class IncompleteBagError(BagError):
    """A bag cut short, or with a missing/inconsistent metadata.yaml.

    ``integrity`` is the ``BagIntegrity`` (see ``integrity.check_bag``)."""

    def __init__(self, message: str, integrity=None):
        super().__init__(message)
        self.integrity = integrity


class BagWriteError(OSError):
    """Writing a bag failed (e.g. ENOSPC); the writer has stopped and closed
    its file.  ``errno``/``strerror``/``filename`` are the OS error's;
    ``messages_written`` the messages handed to the writer before it;
    str() is the one-line report."""

    def __init__(self, message: str, cause: OSError, messages_written: int):
        super().__init__(cause.errno, cause.strerror, cause.filename)
        self.message = message
        self.messages_written = messages_written

    def __str__(self) -> str:
        return self.message

    def __reduce__(self):              # picklable despite the custom __init__
        return (_rebuild_write_error, (self.message, self.errno, self.strerror,
                                       self.filename, self.messages_written))


def _rebuild_write_error(message, errno, strerror, filename, written):
    return BagWriteError(message, OSError(errno, strerror, filename), written)


class BagClosedError(RuntimeError):
    """write()/add_topic() on a closed BagWriter."""
