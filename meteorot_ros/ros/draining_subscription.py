"""A subscription whose callback also takes the messages queued behind the first.

rclpy's executors take one message per subscription each time they wait:
for every message they rebuild the wait set of all the node's entities and
create a task and a coroutine. On a stream of thousands of messages a second
that is most of a recorder's cost: 0.69 ms of CPU per Odometry at 1,000 a
second, and the statistics node lost messages from 2,000 a second
(`bench/recorder_throughput.py`, this 2-core machine). A draining
subscription's callback goes on taking from the same subscription, up to
`batch` messages, until its queue is empty; the executor then waits again as
usual, so timers and services are served between batches.

The messages reach `callback` one by one, in the order the middleware
delivers them, with the same (message, MessageInfo) arguments the executor
would pass.
"""

from __future__ import annotations

__all__ = ["DRAIN_BATCH", "create_draining_subscription"]

DRAIN_BATCH = 500     # messages per executor turn at most (1 s of a 500/s stream)


def create_draining_subscription(node, msg_type, topic: str, callback, qos, *,
                                 raw: bool = False, batch: int = DRAIN_BATCH):
    """`node.create_subscription` whose `callback(message, info)` is called for
    the message the executor took and for up to batch - 1 more already queued."""
    if int(batch) < 1:
        raise ValueError(f"batch must be at least 1, not {batch!r}")
    from rclpy.exceptions import InvalidHandle
    subscription = None

    def on_message(message, info):
        callback(message, info)
        for _ in range(int(batch) - 1):
            try:
                with subscription.handle:
                    taken = subscription.handle.take_message(msg_type, raw)
            except InvalidHandle:           # destroyed by the callback (deactivate)
                return
            if taken is None:
                return
            callback(*taken)

    subscription = node.create_subscription(msg_type, topic, on_message, qos, raw=raw)
    return subscription
