"""How a meteorot process runs its nodes: the one copy of the rclpy boilerplate.

`session` initialises rclpy (with rclpy's own signal handlers off) and
installs SIGINT/SIGTERM handlers that only set a `stop` event, so that the
loop that spins the nodes ends and the nodes close what they hold (the
statistics node its bag) before rclpy shuts down. `spin` is that loop,
`start_worker` the daemon thread a node's long job runs in, and `node_main`
the whole main() of a node process (`simulator_node`, `statistics_node`);
`meteorot run --composed` and `meteorot replay` use the same pieces.
`autostart` takes a managed (lifecycle) node through configure and activate
when its `autostart` parameter is true (docs/reference/ros-interface.md,
"Co-simulation"); `node_main(..., start=autostart)` does so at start-up.

rclpy is imported inside the functions, so that `start_worker` and
`install_stop_signals` cost nothing in a process that starts no node.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import threading

SPIN_PERIOD = 0.1   # s: how often the loop looks at `stop` and `until`


def install_stop_signals(stop: threading.Event) -> None:
    """SIGINT and SIGTERM set `stop` (the spinning loop then ends cleanly)."""
    def handler(signum, frame):
        stop.set()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


@contextlib.contextmanager
def session(args=None):
    """rclpy initialised with `args` (default sys.argv) for the block; yields `stop`.

    rclpy's signal handlers stay off: SIGINT and SIGTERM set the yielded
    threading.Event instead. rclpy is shut down when the block ends.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(args=args if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    install_stop_signals(stop)
    try:
        yield stop
    finally:
        if rclpy.ok():
            rclpy.shutdown()


def spin(target, stop: threading.Event, until=None) -> bool:
    """Spin `target` until `stop` is set, rclpy shuts down or `until()` is true.

    `target` is an executor, or one node that then gets a single-threaded
    executor of its own for the loop. `until` is called after every spin of
    at most SPIN_PERIOD s. Returns whether `until` ended the loop.
    """
    import rclpy
    from rclpy.executors import Executor, SingleThreadedExecutor
    own = None
    executor = target
    if not isinstance(target, Executor):
        own = executor = SingleThreadedExecutor()
        executor.add_node(target)
    try:
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_PERIOD)
            if until is not None and until():
                return True
        return False
    finally:
        if own is not None:
            own.remove_node(target)


def linger(target, stop: threading.Event, seconds: float) -> None:
    """Go on spinning `target` for `seconds` (or until `stop`): what a node
    has just sent (a service reply) goes out before the process ends."""
    import time
    deadline = time.monotonic() + seconds
    spin(target, stop, until=lambda: time.monotonic() >= deadline)


def autostart(node) -> None:
    """Configure and activate a lifecycle node whose `autostart` parameter is
    true (undeclared: true, the contract's default); false leaves it
    unconfigured for a lifecycle manager.

    A refused transition is a ValueError with the node's reason: its
    `configure_error` (or `activate_error`) attribute where it keeps one,
    else the transition's result. A node that is no lifecycle node (no
    trigger_configure) is left as it is, and so is a transition already made
    (a node configured or active before the call). Call it before the node
    spins (the transitions run in the calling thread)."""
    if not hasattr(node, "trigger_configure"):
        return
    if node.has_parameter("autostart") and not node.get_parameter("autostart").value:
        return
    from rclpy.lifecycle import TransitionCallbackReturn
    for transition, attribute, start in (("configure", "configure_error", "unconfigured"),
                                         ("activate", "activate_error", "inactive")):
        if node._state_machine.current_state[1] != start:
            continue                    # done already (a second call changes nothing)
        result = getattr(node, f"trigger_{transition}")()
        if result != TransitionCallbackReturn.SUCCESS:
            reason = getattr(node, attribute, None)
            raise ValueError(reason or f"{transition} transition of "
                                       f"{node.get_fully_qualified_name()} "
                                       f"failed ({result.to_label()})")


def refuse_invalid_transitions(node) -> None:
    """Make a lifecycle node's change_state service answer success false to a
    transition its current state does not have (cleanup from active, ...).

    rclpy's own handler lets rcl_lifecycle's RCLError escape: the client gets
    no reply and the exception ends the node's executor (and process). Call
    once, after LifecycleNode.__init__; a node without the service (or no
    lifecycle node) is left as it is."""
    service = getattr(node, "_service_change_state", None)
    if service is None:
        return
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    handler = service.callback

    def change_state(request, response):
        try:
            return handler(request, response)
        except _rclpy.RCLError:
            state = node._state_machine.current_state[1]
            wanted = request.transition.label or f"id {request.transition.id}"
            node.get_logger().warning(
                f"transition {wanted} refused: not available from state {state}")
            response.success = False
            return response
    service.callback = change_state


def start_worker(target, *args, name: str | None = None, quiet: bool = False
                 ) -> threading.Thread:
    """Run target(*args) in a started daemon thread; returns the thread.

    quiet: an exception ends the thread without a traceback, for a target
    that keeps its own error (`SimulatorNode.run_population` sets
    `node.error`, which the caller reports).
    """
    def run():
        try:
            target(*args)
        except BaseException:
            if not quiet:
                raise
    thread = threading.Thread(target=run, name=name, daemon=True)
    thread.start()
    return thread


def node_main(label: str, make_node, run, args=None, start=None) -> int:
    """The main() of a node process; returns its exit status.

    In a `session`, `make_node()` builds the node, then `start(node)` (when
    given: e.g. `autostart`) starts it: a ValueError of either (a bad
    parameter) prints "<label>: error: ..." and gives status 2. Then
    `run(node, stop)` spins it and returns the status; the node is destroyed
    in any case, before rclpy shuts down.
    """
    with session(args) as stop:
        try:
            node = make_node()
        except ValueError as exc:
            print(f"{label}: error: {exc}", file=sys.stderr)
            return 2
        try:
            if start is not None:
                try:
                    start(node)
                except ValueError as exc:
                    print(f"{label}: error: {exc}", file=sys.stderr)
                    return 2
            return run(node, stop)
        finally:
            node.destroy_node()
