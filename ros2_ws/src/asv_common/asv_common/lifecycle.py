"""Managed nodes (``rclpy.lifecycle``): the base of the simulator and the controller.

The standard ROS 2 node lifecycle, as the stack's managed nodes use it (docs/architecture.md
"Bring-up"):

- **unconfigured**: the parameters are declared (and may be set), nothing is loaded, none of
  the node's own topics, services or timers exist;
- **configure** (``_configure``): read the parameters, load the files (scenario, vessel, the
  compiled MPC), create the publishers, subscriptions, services and timers. A failure (a
  file that does not exist, a malformed vessel YAML, a theta out of its bounds) is logged as
  ``configure failed: <reason>`` (one line), kept in ``configure_error`` and the transition
  returns FAILURE: the node stays unconfigured and can be configured again once the cause
  is fixed. What the failed attempt created is destroyed again;
- **inactive**: configured but not working (the callbacks check ``active``: the simulator
  does not step, the controller does not answer; what arrives is counted);
- **active** (``_activate``): working;
- **deactivate** (``_deactivate``): stop working (the controller zeroes thrust);
- **cleanup**, **shutdown**, an error: every entity configure created is destroyed and
  ``_release`` drops what it loaded (shutdown from active deactivates first).

The transitions run in the node's default callback group, like every topic and service
callback of these nodes: a transition never runs in the middle of a callback.

``autostart`` (a read-only bool parameter, default true; the constructor's ``autostart``
argument, when given, wins): the constructor configures and activates the node and raises
what configure raised, so a node constructed as before works at once (tests, ``./asv run``,
a worker started by hand). False: the node waits, unconfigured, for its
``<node>/change_state`` service (the mission runner, the launch file, by hand: docs/usage.md).
"""

from __future__ import annotations

import threading
import time
import traceback
from dataclasses import dataclass
from typing import Any

from lifecycle_msgs.msg import Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from asv_common import gc_freeze
from asv_common import standard_msgs as sm
from asv_common.config_io import ConfigError

AUTOSTART = "autostart"
#: the log line of a failed configure: ``configure failed: <reason>`` (``failure_in_log``)
CONFIGURE_FAILED = "configure failed: "
SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE

#: the transitions by label (what change_state takes): the state it passes through, its goal
TRANSITIONS: dict[str, tuple[str, str]] = {
    "configure": ("configuring", "inactive"),
    "activate": ("activating", "active"),
    "deactivate": ("deactivating", "inactive"),
    "cleanup": ("cleaningup", "unconfigured"),
    "shutdown": ("shuttingdown", "finalized"),  # from unconfigured, inactive or active
}
#: the state a transition starts from (shutdown has several: not asked again)
START_STATES: dict[str, str] = {
    "configure": "unconfigured",
    "activate": "inactive",
    "deactivate": "active",
    "cleanup": "inactive",
}
#: s without an outcome after which ``LifecycleClient.result`` asks the node's state
OUTCOME_RECHECK = 3.0


def service_names(node: str) -> dict[str, str]:
    """The lifecycle services and topic of the node with fully qualified name ``node``."""
    base = node.rstrip("/")
    return {
        "change_state": f"{base}/change_state",
        "get_state": f"{base}/get_state",
        "transition_event": f"{base}/transition_event",
    }


def one_line(text: str) -> str:
    """``text`` on one line (a YAML parser's message spans several)."""
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def failure_in_log(text: str, transition: str = "configure") -> str | None:
    """The reason of the last ``<transition> failed: <reason>`` line in a node's log output
    (``ManagedNode`` logs one when a transition fails), or None."""
    found = None
    for line in text.splitlines():
        _, marker, reason = line.partition(f"{transition} failed: ")
        if marker:
            found = reason.strip()
    return found


def declare_autostart(node: Node, given: bool | None = None) -> bool:
    """Declare the read-only ``autostart`` parameter (default true; ``given``, when not None,
    is its value whatever a params file says) and return its value."""
    descriptor = ParameterDescriptor(
        name=AUTOSTART,
        type=Parameter.Type.BOOL.value,
        read_only=True,
        description="configure and activate at start; false: a managed lifecycle node that "
        "waits unconfigured for <node>/change_state (the mission runner, the launch file)",
    )
    if given is None:
        return bool(node.declare_parameter(AUTOSTART, True, descriptor).value)
    node.declare_parameter(AUTOSTART, bool(given), descriptor, ignore_override=True)
    return bool(given)


@dataclass
class Requested:
    """A transition requested with ``LifecycleClient.request`` (updated by ``result`` when it
    has to ask the node's state or request the transition again)."""

    transition: str  # a label of TRANSITIONS
    future: Future  # the change_state response
    first_event: int  # the index the node's next transition event gets in ``events``
    since: float = 0.0  # monotonic time of the (last) request or state query
    state_query: Future | None = None  # get_state, once the outcome is overdue
    attempts: int = 1  # change_state requests sent
    from_state: bool | None = None  # the outcome as the node's state told it, once known


def outcome_from_state(transition: str, label: str) -> bool | None | str:
    """What the node's current state ``label`` says of ``transition`` when neither its
    response nor its event arrived: True (it reached its goal), None (still passing through
    it, or a state it cannot be judged from) or "again" (the node is where the transition
    starts: the request or its outcome was lost -- a failed configure returns there too --
    so the transition is requested again and its outcome, now deliverable, decides)."""
    through, goal = TRANSITIONS[transition]
    if label == goal:
        return True
    if label == START_STATES.get(transition):
        return "again"
    return None


class LifecycleClient:
    """Another node's lifecycle services and transition events, used from ``node``.

    ``request(name)`` asks for a transition (change_state); ``result(requested)`` is True or
    False once it is known (the response, or the node's transition event for it: a lost
    service response does not hide the outcome), None before. ``ready()``: the services are
    offered and the event subscription matched from this side.

    Under load discovery is not symmetric: this side can see the node's services and events
    matched before the node has matched this side's response reader and event subscription,
    and then the node's answer and its event are both dropped ("failed to send response"):
    measured on a loaded 2-core machine, a configure that failed at once left the runner
    waiting for its whole start-up timeout. So an outcome overdue by ``recheck`` s is asked
    for: get_state (again every ``recheck`` s until answered), judged by
    ``outcome_from_state``; at the transition's start state the transition is requested
    again."""

    def __init__(self, node: Node, target: str, recheck: float = OUTCOME_RECHECK) -> None:
        names = service_names(target)
        self.node, self.target, self.recheck = node, target, recheck
        self._change = node.create_client(ChangeState, names["change_state"])
        self._get = node.create_client(GetState, names["get_state"])
        self._lock = threading.Lock()
        self.events: list[tuple[str, str]] = []  # (start, goal) labels, in arrival order
        self._events = node.create_subscription(
            TransitionEvent, names["transition_event"], self._on_event, 10
        )

    def _on_event(self, msg: TransitionEvent) -> None:
        with self._lock:
            self.events.append((msg.start_state.label, msg.goal_state.label))

    def ready(self) -> bool:
        return (
            self._change.service_is_ready()
            and self._get.service_is_ready()
            and self._events.get_publisher_count() >= 1
        )

    def request(self, transition: str) -> Requested:
        with self._lock:
            first = len(self.events)
        future = self._change_state(transition)
        return Requested(transition, future, first, since=time.monotonic())

    def _change_state(self, transition: str) -> Future:
        request = ChangeState.Request(transition=Transition(label=transition))
        return self._change.call_async(request)

    def result(self, requested: Requested) -> bool | None:
        if requested.from_state is not None:
            return requested.from_state
        if requested.future.done():
            response = requested.future.result()
            if response is None:
                return None
            if response.success or requested.attempts == 1:
                return bool(response.success)
            # a repeated request refused: a first one delayed, not lost, may have done it
            return self._recheck(requested, confirm=True)
        through, goal = TRANSITIONS[requested.transition]
        with self._lock:
            ends = [g for s, g in self.events[requested.first_event :] if s == through]
        if ends:
            return ends[0] == goal
        return self._recheck(requested)

    def _recheck(self, requested: Requested, confirm: bool = False) -> bool | None:
        """The overdue outcome from the node's state (see the class docstring); ``confirm``:
        a repeated request was refused, so the state alone decides (goal or not), at once."""
        now = time.monotonic()
        query = requested.state_query
        if query is not None and query.done():
            response = query.result()
            requested.state_query = None
            if response is not None:
                verdict = outcome_from_state(requested.transition, response.current_state.label)
                if confirm:
                    requested.from_state = verdict is True
                    return requested.from_state
                if verdict == "again":
                    with self._lock:
                        requested.first_event = len(self.events)
                    requested.future = self._change_state(requested.transition)
                    requested.attempts += 1
                    requested.since = now
                    self.node.get_logger().warning(
                        f"{self.target}: no outcome of {requested.transition} after "
                        f"{self.recheck:g} s and the node is still "
                        f"{response.current_state.label}: requesting it again "
                        f"(attempt {requested.attempts})"
                    )
                    return None
                if verdict is not None:
                    requested.from_state = bool(verdict)
                    return requested.from_state
        # a first query at once to confirm, else when overdue; an unanswered one again then
        if now - requested.since >= self.recheck or (confirm and requested.state_query is None):
            requested.state_query = self.get_state()
            requested.since = now
        return None

    def get_state(self) -> Future:
        """get_state; the future's result has ``current_state.label``."""
        return self._get.call_async(GetState.Request())

    def destroy(self) -> None:
        self.node.destroy_client(self._change)
        self.node.destroy_client(self._get)
        self.node.destroy_subscription(self._events)


class _Entities:
    """The publishers, subscriptions, services, clients and timers of a node at one moment."""

    KINDS = ("publishers", "subscriptions", "services", "clients", "timers")

    def __init__(self, node: Node) -> None:
        self.ids = {kind: {id(e) for e in getattr(node, kind)} for kind in self.KINDS}

    def destroy_newer(self, node: Node) -> int:
        """Destroy every entity ``node`` has now that it did not have then; how many."""
        count = 0
        for kind in self.KINDS:
            destroy = getattr(node, f"destroy_{kind[:-1]}")
            for entity in [e for e in getattr(node, kind) if id(e) not in self.ids[kind]]:
                destroy(entity)
                count += 1
        return count


class ManagedNode(LifecycleNode):
    """A lifecycle node whose subclass implements ``_configure`` (raise ConfigError or
    ValueError with the reason), ``_activate``, ``_deactivate`` and ``_release``; see the
    module docstring. The subclass's constructor declares its parameters, then calls
    ``declare_autostart`` and, at its end, ``_start(autostart)``."""

    def __init__(self, node_name: str, **kwargs: Any) -> None:
        super().__init__(node_name, **kwargs)
        self.configure_error: str | None = None  # the reason of the last failed configure
        self._configure_exception: Exception | None = None
        self._active = False
        self._before_configure: _Entities | None = None
        self._ignored_reported = 0  # ``lifecycle_diagnostic``: ignored at the last report

    # --- for subclasses ---------------------------------------------------------------------
    def _configure(self) -> None:
        raise NotImplementedError

    def _activate(self) -> None:
        """Start working (called before ``active`` turns true)."""

    def _deactivate(self) -> None:
        """Stop working (called after ``active`` turned false)."""

    def _release(self) -> None:
        """Drop what ``_configure`` loaded (its entities are destroyed already)."""

    @property
    def active(self) -> bool:
        return self._active

    @property
    def lifecycle_state(self) -> str:
        """The current state's label: unconfigured, inactive, active, finalized, ..."""
        return str(self._state_machine.current_state[1])

    def _start(self, autostart: bool) -> None:
        """Autostart: configure and activate now; a failure destroys the node and raises what
        configure raised (ConfigError for a configuration problem)."""
        if not autostart:
            self.get_logger().info(
                f"unconfigured: waiting for {self.get_fully_qualified_name()}/change_state"
            )
            return
        if self.trigger_configure() != SUCCESS:
            exc = self._configure_exception or ConfigError(self.configure_error or "unknown")
            self.destroy_node()
            raise exc
        if self.trigger_activate() != SUCCESS:
            self.destroy_node()
            raise RuntimeError(f"{self.get_fully_qualified_name()}: activate failed")

    def destroy_node(self) -> None:
        """Destroy the node and its lifecycle state machine (rclpy 7.1 leaves the machine,
        and with it the rcl node and its /rosout registration, to the garbage collector)."""
        super().destroy_node()
        self._state_machine.destroy_when_not_in_use()

    # --- transitions ------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._before_configure = _Entities(self)
        try:
            self._configure()
        except Exception as exc:  # every failure has a reason, logged; the node stays as it was
            reason = one_line(str(exc))
            if not isinstance(exc, ValueError):  # ConfigError is one: a configuration problem
                reason = f"{type(exc).__name__}: {reason}"
                self.get_logger().error(traceback.format_exc())
            self._teardown()
            self.configure_error, self._configure_exception = reason, exc
            self.get_logger().error(CONFIGURE_FAILED + reason)
            return FAILURE
        self.configure_error, self._configure_exception = None, None
        gc_freeze.after_configure()  # a node process only (asv_common.gc_freeze)
        return super().on_configure(state)

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            self._activate()
        except Exception as exc:
            self.get_logger().error(f"activate failed: {type(exc).__name__}: {exc}")
            return FAILURE
        self._active = True
        return super().on_activate(state)

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._deactivate()
        return super().on_deactivate(state)

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._teardown()
        return super().on_cleanup(state)

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._active:
            self._active = False
            self._deactivate()
        self._teardown()
        return super().on_shutdown(state)

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._active = False
        self._teardown()
        return SUCCESS  # back to unconfigured

    def _teardown(self) -> None:
        if self._before_configure is not None:
            self._before_configure.destroy_newer(self)
            self._before_configure = None
        self._release()

    # --- diagnostics --------------------------------------------------------------------------
    def lifecycle_diagnostic(self, name: str, ignored: int) -> Any:
        """The DiagnosticStatus of a node that is not active: ERROR after a failed configure
        (its reason the message), WARN while inactive if messages were ignored since the last
        report (``ignored``: how many so far), otherwise OK naming the state."""
        state = self.lifecycle_state
        new, self._ignored_reported = ignored - self._ignored_reported, ignored
        if self.configure_error is not None and state == "unconfigured":
            level, message = sm.ERROR, CONFIGURE_FAILED + self.configure_error
        elif state == "inactive" and new > 0:
            level, message = sm.WARN, f"inactive: {new} message(s) ignored since the last report"
        else:
            waits = {"unconfigured": "configure", "inactive": "activate"}.get(state)
            level, message = sm.OK, state + (f": waiting for {waits}" if waits else "")
        values = {"lifecycle_state": state, "ignored_inactive": ignored}
        return sm.diagnostic_status(name, level, message, values, self.get_namespace())


__all__ = [
    "AUTOSTART",
    "CONFIGURE_FAILED",
    "FAILURE",
    "SUCCESS",
    "TRANSITIONS",
    "OUTCOME_RECHECK",
    "START_STATES",
    "LifecycleClient",
    "ManagedNode",
    "Requested",
    "outcome_from_state",
    "declare_autostart",
    "failure_in_log",
    "one_line",
    "service_names",
]
