"""Exact repeats: a message published again unchanged (same episode, step and content).

The lockstep loop publishes a message again, unchanged, where a subscriber may have missed
it (``asv_common.delivery``): the simulator's current state to a subscription matched after it
was published and after ``resend_period`` without a command; the controller's current answer
likewise, and when the state it answered arrives again. Every consumer treats such an exact
repeat as the one message it repeats (``RepeatFilter``): counted as a repeat, not used or
written twice, never a duplicate. A message for the same (episode, step) with another
content is not a repeat: the consumer handles it as a duplicate (first kept, counted).

ROS-free: messages are compared field by field (``same_message``), duck-typed on the
``get_fields_and_field_types()`` of ROS 2 Python messages, NaN equal to NaN (a failed solve's
sensitivity is NaN; its repeat is still a repeat).
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from typing import Any

import numpy as np


def _same_value(a: Any, b: Any) -> bool:
    if hasattr(a, "get_fields_and_field_types") or hasattr(a, "__dict__"):
        return same_message(a, b)
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, str | bytes | int | bool) or a is None:
        return bool(a == b)
    if isinstance(a, list | tuple) and a and hasattr(a[0], "get_fields_and_field_types"):
        return len(a) == len(b) and all(same_message(x, y) for x, y in zip(a, b, strict=True))
    try:  # array.array, numpy arrays, sequences of numbers
        left, right = np.asarray(a), np.asarray(b)
    except (TypeError, ValueError):
        return bool(a == b)
    if left.shape != right.shape:
        return False
    if left.dtype.kind in "fc" and right.dtype.kind in "fc":
        return bool(np.array_equal(left, right, equal_nan=True))
    return bool(np.array_equal(left, right))


def same_message(a: Any, b: Any) -> bool:
    """Whether two messages of one type carry the same content (every field; NaN == NaN)."""
    if type(a) is not type(b):
        return False
    fields = getattr(a, "get_fields_and_field_types", None)
    if fields is not None:
        names = list(fields())
    elif hasattr(a, "__dict__"):  # a duck-typed message (e.g. a SimpleNamespace)
        names = list(vars(a))
        if names != list(vars(b)):
            return False
    else:
        return _same_value(a, b)
    return all(_same_value(getattr(a, name), getattr(b, name)) for name in names)


class RepeatFilter:
    """Tells an exact repeat of a stream's last message from a new message.

    ``is_repeat(stream, episode, step, content)``: True if the stream's last message had the
    same episode and step and ``same(previous, content)`` (then counted in ``repeats``);
    otherwise the message becomes the stream's last one and False is returned. Only the last
    message per stream is kept: a repeat always repeats the message currently being answered
    (one publisher's messages arrive in order).
    """

    def __init__(self, same: Callable[[Any, Any], bool] = same_message) -> None:
        self._same = same
        self._last: dict[str, tuple[int, int, Any]] = {}
        self.repeats: Counter[str] = Counter()

    def is_repeat(self, stream: str, episode: int, step: int, content: Any) -> bool:
        last = self._last.get(stream)
        if last is not None and last[0] == episode and last[1] == step:
            if self._same(last[2], content):
                self.repeats[stream] += 1
                return True
        self._last[stream] = (episode, step, content)
        return False

    def forget(self, stream: str | None = None) -> None:
        """Forget the last message of ``stream`` (of every stream when None)."""
        if stream is None:
            self._last.clear()
        else:
            self._last.pop(stream, None)


__all__ = ["RepeatFilter", "same_message"]
