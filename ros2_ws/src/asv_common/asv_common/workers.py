"""Episode workers on the ROS graph: their namespaces, names inside them and their discovery.

A worker is one simulator + MPC controller pair in a namespace of its own (``/worker_0``,
...), so that its topics and services (relative names: ``vessel_state``, ``reset_episode``,
``asv_mpc_controller/set_parameters_atomically``) resolve to ``/worker_0/vessel_state``, ...
The root namespace ``/`` is a worker too: the single stack of a W = 1 run lives there, with
the names it always had. Every consumer of the workers (learner, recorder, mission monitor,
report, offline update, replay) names them through the helpers here, so a namespace means
the same thing everywhere:

- ``worker_namespace(i)``: the namespace the mission gives worker ``i`` of a W > 1 run;
- ``normalize_namespace`` / ``join_name`` / ``split_name``: absolute namespaces, a relative
  name inside one, and a recorded name split into (namespace, base name);
- ``name_matches``: whether a recorded topic is the one a reader asks for (an absolute name
  exactly; a relative name by its last segments, in any namespace);
- ``find_workers``: the namespaces that offer a worker's reset service (ROS-free: it takes
  what ``Node.get_service_names_and_types()`` returns), how the learner, the recorder and
  the monitor find a worker started by hand on another host.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence

from asv_common import names

ROOT = "/"
WORKER_PREFIX = "worker_"
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def worker_namespace(index: int) -> str:
    """``/worker_<index>``: the namespace of worker ``index`` (0-based) of a W > 1 run."""
    if index < 0:
        raise ValueError(f"worker index must be >= 0, got {index}")
    return f"/{WORKER_PREFIX}{index}"


def mission_namespaces(workers: int) -> tuple[str, ...]:
    """The namespaces of a run's ``workers`` workers: W = 1 keeps the single stack in the
    root namespace (the names it always had); W > 1 gives ``/worker_0`` ... ``/worker_<W-1>``."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    return (ROOT,) if workers == 1 else tuple(worker_namespace(i) for i in range(workers))


def check_namespace(namespace: str) -> str | None:
    """Why ``namespace`` is not a valid ROS namespace ("" or "/" is the caller's own / the
    root; tokens of letters, digits and _ not starting with a digit), or None."""
    text = namespace.strip()
    if text in ("", ROOT):
        return None
    parts = text.strip("/").split("/")
    bad = [p for p in parts if not _TOKEN.match(p)]
    if bad or text.endswith("/"):
        return f"{namespace!r} is no ROS namespace (tokens of letters, digits and _)"
    return None


def check_namespaces(namespaces: Sequence[str]) -> str | None:
    """Why a list of worker namespaces (a ``workers`` parameter) is not valid, or None: at
    least one, each valid, no two the same once absolute ("" and "/" are the same)."""
    if not namespaces:
        return "must name at least one namespace"
    for ns in namespaces:
        reason = check_namespace(ns)
        if reason is not None:
            return reason
    absolute = [normalize_namespace(ns) for ns in namespaces]
    if len(set(absolute)) != len(absolute):
        return f"must be unique, got {list(namespaces)}"
    return None


def normalize_namespace(namespace: str, base: str = ROOT) -> str:
    """The absolute form of ``namespace`` ("" = ``base``; relative ones resolve against
    ``base``): ``/``, ``/worker_0``, ``/site_a/worker_3``."""
    reason = check_namespace(namespace)
    if reason is not None:
        raise ValueError(reason)
    text = namespace.strip()
    if text == "":
        text = base
    elif not text.startswith("/"):
        text = join_name(base, text)
    return ROOT if text == ROOT else "/" + text.strip("/")


def join_name(namespace: str, name: str) -> str:
    """``name`` inside ``namespace`` (an absolute ``name`` stays as it is)."""
    if name.startswith("/"):
        return name
    ns = namespace.rstrip("/")
    return f"{ns}/{name}" if ns.startswith("/") else f"/{ns}/{name}" if ns else f"/{name}"


def split_name(full_name: str, base: str) -> tuple[str, str] | None:
    """(namespace, base name) of a recorded/graph name whose last segments are ``base``
    (e.g. ``/worker_0/vessel_state`` with base ``vessel_state``: ``("/worker_0",
    "vessel_state")``), or None if it is not that name."""
    base = base.strip("/")
    full = "/" + full_name.strip("/")
    if full == "/" + base:
        return ROOT, base
    if full.endswith("/" + base):
        return full[: -len(base) - 1], base
    return None


def name_matches(full_name: str, wanted: str) -> bool:
    """A reader's name against a recorded one: an absolute ``wanted`` must be equal; a
    relative one matches the recorded name's last segments in any namespace (``vessel_state``
    is ``/vessel_state`` and ``/worker_3/vessel_state``)."""
    if wanted.startswith("/"):
        return full_name == wanted
    return split_name(full_name, wanted) is not None


def topic_namespace(full_name: str, base: str) -> str:
    """The namespace of a recorded topic named ``<namespace>/<base>`` (ValueError if not)."""
    parts = split_name(full_name, base)
    if parts is None:
        raise ValueError(f"{full_name!r} is no {base!r} topic")
    return parts[0]


def worker_label(namespace: str) -> str:
    """A worker's name for files and logs: ``worker_0`` for ``/worker_0``, ``root`` for ``/``."""
    ns = normalize_namespace(namespace)
    return "root" if ns == ROOT else ns.strip("/")


def find_workers(
    services: Iterable[tuple[str, Sequence[str]]], reset_service: str = names.RESET_EPISODE
) -> list[str]:
    """The namespaces offering ``<namespace>/<reset_service>`` of type ResetEpisode in the
    graph's services (``Node.get_service_names_and_types()``), sorted."""
    found = set()
    for name, types in services:
        if names.RESET_EPISODE_TYPE not in types:
            continue
        parts = split_name(name, reset_service)
        if parts is not None and parts[1] == reset_service.strip("/"):
            found.add(parts[0])
    return sorted(found)


__all__ = [
    "ROOT",
    "WORKER_PREFIX",
    "check_namespace",
    "check_namespaces",
    "find_workers",
    "join_name",
    "mission_namespaces",
    "name_matches",
    "normalize_namespace",
    "split_name",
    "topic_namespace",
    "worker_label",
    "worker_namespace",
]
