"""The test kinds that conftest.py marks (``-m unit`` / ``integration`` / ``system``)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SRC = REPO / "ros2_ws" / "src"


@pytest.fixture
def kind_of_test(request: pytest.FixtureRequest) -> Callable[[Path, set[str]], str]:
    for plugin in request.config.pluginmanager.get_plugins():
        found = getattr(plugin, "kind_of_test", None)
        if callable(found):
            return found
    raise AssertionError("the root conftest.py's kind_of_test hook helper is not loaded")


def test_kinds__by_place_fixtures_and_processes(kind_of_test) -> None:
    policy = SRC / "asv_mpc_controller" / "test" / "test_policy.py"
    assert kind_of_test(policy, {"vessel", "tmp_path"}) == "unit"
    assert kind_of_test(policy, {"ros_context"}) == "integration"
    assert kind_of_test(policy, {"ros_process"}) == "system"
    # a module that starts processes itself (subprocess) is a system test whatever its fixtures
    assert kind_of_test(SRC / "asv_common" / "test" / "test_node_signals.py", set()) == "system"
    assert kind_of_test(REPO / "tests" / "system" / "test_bad_input.py", set()) == "system"
    assert kind_of_test(REPO / "tests" / "integration" / "test_colcon_build.py", set()) == "system"
    assert kind_of_test(Path(__file__), set()) == "unit"


def test_kinds__this_test_is_marked_unit(request: pytest.FixtureRequest) -> None:
    kinds = [k for k in ("unit", "integration", "system") if request.node.get_closest_marker(k)]
    assert kinds == ["unit"]
