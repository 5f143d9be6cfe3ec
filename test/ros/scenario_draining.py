"""A publisher and a subscription of one process, the subscription's executor
idle while `count` messages are queued; then one executor turn at a time.

    python scenario_draining.py COUNT BATCH   (BATCH 0: a plain subscription)

Prints one JSON object: the messages each of the first turns delivered, and
every message in the order received.
"""

import json
import sys
import time

import rclpy
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from meteorot_ros.ros.draining_subscription import create_draining_subscription

count, batch = int(sys.argv[1]), int(sys.argv[2])
rclpy.init()
node = rclpy.create_node("draining_scenario")
qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=count,
                 reliability=ReliabilityPolicy.RELIABLE)
received = []
if batch:
    create_draining_subscription(node, String, "chatter",
                                 lambda msg, info: received.append(msg.data), qos, batch=batch)
else:
    node.create_subscription(String, "chatter", lambda msg, info: received.append(msg.data), qos)
publisher = node.create_publisher(String, "chatter", qos)
deadline = time.monotonic() + 30
while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
    time.sleep(0.05)
for k in range(count):
    publisher.publish(String(data=str(k)))
# the precondition, read: every message acknowledged, so in the subscription's queue
if not publisher.wait_for_all_acked(Duration(seconds=30)):
    sys.exit("the subscription did not acknowledge every message in 30 s")
executor = SingleThreadedExecutor()
executor.add_node(node)
turns = []
while len(received) < count and time.monotonic() < deadline + 30:
    before = len(received)
    executor.spin_once(timeout_sec=1.0)
    turns.append(len(received) - before)
print(json.dumps({"turns": turns[:5], "received": received}))
rclpy.shutdown()
