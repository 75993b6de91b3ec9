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


@dataclass(frozen=True)
class Requested:
    """A transition requested with ``LifecycleClient.request``."""

    transition: str  # a label of TRANSITIONS
    future: Future  # the change_state response
    first_event: int  # the index the node's next transition event gets in ``events``


class LifecycleClient:
    """Another node's lifecycle services and transition events, used from ``node``.

    ``request(name)`` asks for a transition (change_state); ``result(requested)`` is True or
    False once it is known (the response, or the node's transition event for it: a lost
    service response does not hide the outcome), None before. ``ready()``: the services are
    offered and the event subscription matched, so no event of a transition requested from
    then on is missed."""

    def __init__(self, node: Node, target: str) -> None:
        names = service_names(target)
        self.node, self.target = node, target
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
        request = ChangeState.Request(transition=Transition(label=transition))
        return Requested(transition, self._change.call_async(request), first)

    def result(self, requested: Requested) -> bool | None:
        if requested.future.done():
            response = requested.future.result()
            return None if response is None else bool(response.success)
        through, goal = TRANSITIONS[requested.transition]
        with self._lock:
            ends = [g for s, g in self.events[requested.first_event :] if s == through]
        return None if not ends else ends[0] == goal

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
    "LifecycleClient",
    "ManagedNode",
    "Requested",
    "declare_autostart",
    "failure_in_log",
    "one_line",
    "service_names",
]
