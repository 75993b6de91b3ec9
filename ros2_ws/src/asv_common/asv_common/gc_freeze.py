"""A node process moves what it holds after configure out of the garbage collector's reach.

CPython's cyclic collector traverses every tracked object at each full collection. A node
process holds tens of thousands of long-lived ones after configure (rclpy, the message
classes, the compiled MPC's wrappers) and makes garbage at every step, so collections come
often and each one walks all of them. ``gc.freeze()`` after configure puts those objects in
a permanent generation the collector skips. Measured (``benchmarks/ros_overhead.py --seeds
0 1 2``, W = 1, two A-B-A series; per-step time through the nodes over the ROS-free loop):
with the freeze 1.155, 1.172, 1.143, 1.162; without 1.292, 1.175 (the VM's speed drifted
1.8x between the runs: the effect is between ~3 and ~12 %).

Only node processes freeze (``spin_until_shutdown`` enables it): a test process that builds
and destroys many nodes would keep their cyclic garbage forever. ``ASV_GC_FREEZE=0`` turns it
off (A-B measurements).
"""

from __future__ import annotations

import gc
import os

GC_FREEZE_ENV = "ASV_GC_FREEZE"
_enabled = False


def enable_for_this_process() -> None:
    """Called by a node process's main: freeze after every successful configure."""
    global _enabled
    _enabled = os.environ.get(GC_FREEZE_ENV, "1").strip() != "0"


def after_configure() -> bool:
    """Collect, then freeze what survives (if enabled); True if it froze."""
    if not _enabled:
        return False
    gc.collect()
    gc.freeze()
    return True


__all__ = ["GC_FREEZE_ENV", "after_configure", "enable_for_this_process"]
