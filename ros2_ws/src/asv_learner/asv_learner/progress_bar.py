"""Progress of the ROS-free tools (``evaluate``, ``gradient_truth``, ``offline``): a tqdm bar
on stderr -- stdout keeps only the result, so ``> result.txt`` stays clean -- and nothing at
all with ``--no-progress`` (``enabled=False``).

``episode_progress(runner, total, desc)`` feeds the bar from the runner's ``on_episode``
(``ClosedLoopRunner`` / ``ParallelRunner``: called as each episode finishes, whichever worker
ran it) with the last episode's J and whether it docked; ``counting_bar`` is a bare bar for
other units of work (the offline update's files)."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Iterator
from typing import Any, TextIO

#: the help text of every tool's switch
NO_PROGRESS_HELP = "no progress bar (on stderr; the result on stdout is the same)"


@contextlib.contextmanager
def counting_bar(
    total: int, desc: str, unit: str, *, enabled: bool = True, stream: TextIO | None = None
) -> Iterator[Any]:
    """A tqdm bar of ``total`` ``unit`` on ``stream`` (stderr), closed on exit; with
    ``enabled`` false a bar that prints nothing (tqdm's ``disable``)."""
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        desc=desc,
        unit=unit,
        file=stream if stream is not None else sys.stderr,
        disable=not enabled,
        dynamic_ncols=True,
        smoothing=0.0,  # remaining time from the average so far
    )
    try:
        yield bar
    finally:
        bar.close()


@contextlib.contextmanager
def episode_progress(
    runner: Any, total: int, desc: str, *, enabled: bool = True, stream: TextIO | None = None
) -> Iterator[Any]:
    """The bar over ``total`` episodes while the block runs ``runner.run_many``."""
    with counting_bar(total, desc, "episode", enabled=enabled, stream=stream) as bar:
        docked = 0

        def finished(outcome: Any) -> None:
            nonlocal docked
            docked += bool(getattr(outcome, "docked", False))
            bar.set_postfix_str(f"J {float(outcome.cost):.1f}, docked {docked}", refresh=False)
            bar.update(1)

        previous = getattr(runner, "on_episode", None)
        runner.on_episode = finished
        try:
            yield bar
        finally:
            runner.on_episode = previous


__all__ = ["NO_PROGRESS_HELP", "counting_bar", "episode_progress"]
