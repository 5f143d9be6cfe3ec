"""Closing a bag when SIGINT/SIGTERM arrives: ``install_signal_close``.

The handler closes the writer (deferred to the end of an interrupted
``write()``, see ``BagWriter.request_close``) and then hands the signal on
to the handler that was there before.

In a ROS node (rclpy owns SIGINT): close the writer in the ``finally`` after
spinning (rclpy turns SIGINT into KeyboardInterrupt/ExternalShutdownException),
and call ``install_signal_close(writer, signals=(signal.SIGTERM,))`` after
``rclpy.init()`` so that SIGTERM also closes the bag before the process ends.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Iterable
from typing import Any

from meteorot_ros.bags.errors import BagError
from meteorot_ros.bags.writer import BagWriter

__all__ = ["install_signal_close"]


def install_signal_close(writer: BagWriter,
                         signals: Iterable[int] = (signal.SIGINT, signal.SIGTERM)):
    """Close ``writer`` when one of ``signals`` arrives, then hand the signal
    on to the handler that was there before (SIGINT's default raises
    KeyboardInterrupt; a default SIGTERM then ends the process by the signal;
    an ignored signal stays ignored).  Must be called from the main thread.
    Returns a function that restores the previous handlers."""
    if threading.current_thread() is not threading.main_thread():
        raise BagError("install_signal_close() must be called from the main thread")
    previous: dict[int, Any] = {}

    def handler(signum, frame):
        def chain() -> None:
            old = previous.get(signum, signal.SIG_DFL)
            if callable(old):
                old(signum, frame)          # SIGINT's default raises KeyboardInterrupt
            elif old == signal.SIG_IGN:
                return
            else:                           # SIG_DFL (or None): die by the signal
                signal.signal(signum, signal.SIG_DFL)
                os.kill(os.getpid(), signum)

        # closed now -> chain now; else the interrupted write() closes and
        # then chains, so nothing is raised while the MCAP writer is mid-record
        if writer.request_close(then=chain):
            chain()

    for signum in signals:
        previous[signum] = signal.signal(signum, handler)

    def restore() -> None:
        for signum, old in previous.items():
            signal.signal(signum, old if old is not None else signal.SIG_DFL)

    return restore
