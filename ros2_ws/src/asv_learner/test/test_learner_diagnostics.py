"""asv_learner.learner_diagnostics: the learner's diagnostic levels."""

from __future__ import annotations

from asv_common import standard_msgs as sm
from asv_learner.learner_diagnostics import learner_diagnostic


def _level(status, counters=None, before=None, lost=None):
    d = learner_diagnostic("l", "", status, counters or {}, before or {}, lost or {})
    return sm.level_of(d), d.message, {kv.key: kv.value for kv in d.values}


def test_levels__ok_warn_on_new_trouble_or_a_lost_worker_error_on_error():
    level, message, values = _level(
        {"phase": "collecting", "update": 2, "updates": 13}, {"transitions": 50, "gaps": 1},
        {"gaps": 1},
    )  # fmt: skip
    assert level == sm.OK and message == "collecting, update 2/13"
    assert values["phase"] == "collecting" and values["transitions"] == "50"
    level, message, _ = _level({"phase": "collecting"}, {"duplicates": 2}, {"duplicates": 0})
    assert level == sm.WARN and "duplicates 2" in message
    level, message, values = _level({"phase": "collecting"}, lost={"/worker_1": {"why": "x"}})
    assert level == sm.WARN and "/worker_1" in message and values["lost_workers"] == "/worker_1"
    level, message, _ = _level({"phase": "error", "error": "no controller"})
    assert level == sm.ERROR and "no controller" in message
