"""Managed bring-up: the runner's side of the lifecycle nodes (simulators, controllers).

The mission runner starts every simulator and controller with ``autostart: false`` (they wait
unconfigured) and drives them over their lifecycle services, in order and on events, never
on timers:

1. **wait** until every node offers ``change_state`` and ``get_state`` and this node's
   subscription of its ``transition_event`` is matched (so no outcome can be missed);
2. **configure** every node at once (the controllers build their MPC meanwhile, in parallel)
   and wait for each outcome: the service response, or the node's transition event should a
   response be lost. One that fails stops the bring-up with the node and its reason
   (``reason_of(node, transition)``: the ``configure failed: <reason>`` line of its log, or
   the in-process node's ``configure_error``);
3. **activate** every node likewise;
4. done: the runner then waits for the graph (recorder and controllers subscribed) and starts
   the learner.

``BringUp.step()`` never blocks: the runner's supervision loop calls it, so interrupts, dying
nodes and the start-up timeout are watched meanwhile. The launch file runs the same bring-up
through the executable ``asv_bringup.bring_up`` (its own loop, the reasons from /rosout).
``order`` lists the transitions in the order their outcomes arrived (the tests check
configure-all-then-activate from it).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from asv_common.lifecycle import LifecycleClient, Requested

PHASES = ("configure", "activate")


@dataclass(frozen=True)
class BringUpFailure:
    reason: str
    details: list[str] = field(default_factory=list)


class BringUp:
    """Configure, then activate, the managed nodes ``targets`` (fully qualified names), with a
    ``client`` per node (``asv_common.lifecycle.LifecycleClient`` on ``node``)."""

    def __init__(
        self,
        node: Any,
        targets: Iterable[str],
        reason_of: Callable[[str, str], str | None],
        report_line: Callable[[str], None] = print,
        details_of: Callable[[str], list[str]] = lambda target: [],
        client: Callable[[Any, str], Any] = LifecycleClient,
    ) -> None:
        self.clients = {t: client(node, t) for t in targets}
        self.reason_of, self.details_of, self.report_line = reason_of, details_of, report_line
        self.phase = "wait"  # wait, configure, activate, done
        self.pending: dict[str, Requested] = {}
        self.order: list[tuple[str, str]] = []  # (transition, target) as outcomes arrived
        self._since = time.monotonic()

    @property
    def done(self) -> bool:
        return self.phase == "done"

    def drop(self, target: str) -> None:
        """Stop waiting for ``target`` (its worker was lost)."""
        client = self.clients.pop(target, None)
        self.pending.pop(target, None)
        if client is not None:
            client.destroy()

    def waiting_for(self) -> list[str]:
        """What the bring-up still waits for (the start-up timeout's message)."""
        if self.phase == "wait":
            return [f"{t}'s lifecycle services" for t, c in self.clients.items() if not c.ready()]
        return [f"{t} to {self.phase}" for t in self.pending]

    def step(self) -> BringUpFailure | None:
        """Advance as far as the outcomes so far allow; a failure stops the bring-up."""
        if self.phase == "wait":
            if not all(c.ready() for c in self.clients.values()):
                return None
            self._request(PHASES[0])
        while self.phase in PHASES:
            for target, requested in list(self.pending.items()):
                result = self.clients[target].result(requested)
                if result is None:
                    continue
                del self.pending[target]
                if not result:
                    return self._failure(self.phase, target)
                self.order.append((self.phase, target))
            if self.pending:
                return None
            took = time.monotonic() - self._since
            self.report_line(f"{self.phase}d {', '.join(self.clients)} in {took:.1f} s")
            following = PHASES.index(self.phase) + 1
            if following == len(PHASES):
                self.phase = "done"
            else:
                self._request(PHASES[following])
        return None

    def _request(self, transition: str) -> None:
        self.phase, self._since = transition, time.monotonic()
        self.pending = {t: c.request(transition) for t, c in self.clients.items()}

    def _failure(self, transition: str, target: str) -> BringUpFailure:
        reason = self.reason_of(target, transition) or "no reason given (see its log)"
        self.phase = "failed"
        return BringUpFailure(
            f"bring-up stopped: {target} failed to {transition}: {reason}",
            self.details_of(target),
        )

    def close(self) -> None:
        for target in list(self.clients):
            self.drop(target)


__all__ = ["PHASES", "BringUp", "BringUpFailure"]
