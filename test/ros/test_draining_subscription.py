"""A draining subscription takes the queued messages in one executor turn
(ros.draining_subscription), in order, none lost, at most `batch` a turn;
a plain rclpy subscription takes one a turn (why the recorder drains)."""

from __future__ import annotations

import json
import sys

import pytest

from ros_helpers import HERE, run_isolated

COUNT = 1200


def _scenario(env, batch: int) -> dict:
    out = run_isolated([sys.executable, str(HERE / "scenario_draining.py"), str(COUNT),
                        str(batch)], env, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_turn_takes_up_to_batch_queued_messages_in_order(ros_env):
    result = _scenario(ros_env, 500)
    assert result["received"] == [str(k) for k in range(COUNT)]
    assert result["turns"][:3] == [500, 500, 200]


def test_a_plain_subscription_takes_one_message_a_turn(ros_env):
    result = _scenario(ros_env, 0)
    assert result["received"] == [str(k) for k in range(COUNT)]
    assert result["turns"] == [1, 1, 1, 1, 1]


def test_a_batch_below_one_is_refused():
    from meteorot_ros.ros.draining_subscription import create_draining_subscription
    with pytest.raises(ValueError, match="batch must be at least 1, not 0"):
        create_draining_subscription(None, None, "chatter", print, None, batch=0)
