"""The shipped Foxglove layout: well formed, the frame and topics of the stack, fields that exist
in the plotted messages; its copy for W workers."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from asv_common import frames, names
from asv_live.layout import (
    LAYOUT_FILE,
    for_workers,
    layout_topics,
    load_layout,
    main,
    panels,
    split_path,
)
from asv_recording.msg_definitions import import_type

MAP_TOPICS = [
    "/odom",
    "/travelled_path",
    "/reference_path",
    "/mpc_horizon",
    "/scenario_markers",
    "/mpc_markers",
    "/thruster_markers",
]
TOPIC_TYPES = {
    **{f"/{t}": ty for t, ty in names.STANDARD_TOPICS.items()},
    "/vessel_state": names.VESSEL_STATE_TYPE,
    "/thruster_command": names.THRUSTER_COMMAND_TYPE,
    "/policy_sensitivity": names.POLICY_SENSITIVITY_TYPE,
    "/learning_update": names.LEARNING_UPDATE_TYPE,
}


def mosaic_leaves(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"}
    assert node["direction"] in ("row", "column")
    return mosaic_leaves(node["first"]) + mosaic_leaves(node["second"])


def test_layout__every_panel_placed_once_and_configured():
    layout = load_layout()
    assert set(layout) >= {"configById", "layout", "globalVariables", "userNodes"}
    leaves = mosaic_leaves(layout["layout"])
    assert sorted(leaves) == sorted(layout["configById"])
    assert all(re.fullmatch(r"(3D|Plot)![a-z_]+", pid) for pid in leaves)


def test_layout__3d_panel_in_the_world_frame_with_the_paths_and_markers():
    (config,) = panels(load_layout(), "3D").values()
    assert config["followTf"] == frames.WORLD_FRAME == "map"
    assert config["followMode"] == "follow-none"
    assert list(config["topics"]) == MAP_TOPICS
    assert all(settings["visible"] for settings in config["topics"].values())
    for topic in ("/travelled_path", "/reference_path", "/mpc_horizon"):
        assert config["topics"][topic]["type"] == "line"  # nav_msgs/Path as a line
    grid = next(iter(config["layers"].values()))
    assert grid["layerId"] == "foxglove.Grid" and grid["frameId"] == "map"


def test_layout__plots_of_j_thrust_and_solve_time_on_fields_that_exist():
    plots = panels(load_layout(), "Plot")
    values = {pid: [p["value"] for p in c["paths"]] for pid, c in plots.items()}
    assert values == {
        "Plot!asv_j": ["/learning_update.j_estimate", "/learning_update.evaluation_j"],
        "Plot!asv_thrust": [f"/thruster_command.force[{i}]" for i in range(3)],
        "Plot!asv_solve": [
            "/policy_sensitivity.solve_time",
            "/policy_sensitivity.sensitivity_time",
        ],
    }
    for paths in values.values():
        for value in paths:
            topic, rest = split_path(value)
            field = re.match(r"\.(\w+)", rest).group(1)
            fields = import_type(TOPIC_TYPES[topic]).get_fields_and_field_types()
            assert field in fields, f"{value}: no field {field!r}"


def test_layout__names_only_topics_the_stack_publishes():
    assert set(layout_topics(load_layout())) <= set(TOPIC_TYPES)


def test_for_workers__worker_topics_per_namespace_learner_topics_once():
    layout = load_layout()
    assert for_workers(layout, ["/"]) == layout
    two = for_workers(layout, ["/worker_0", "/worker_1"])
    (config,) = panels(two, "3D").values()
    assert list(config["topics"]) == [f"/worker_{i}{t}" for t in MAP_TOPICS for i in (0, 1)]
    thrust = panels(two, "Plot")["Plot!asv_thrust"]["paths"]
    assert [(p["value"], p["label"]) for p in thrust[:2]] == [
        ("/worker_0/thruster_command.force[0]", "thruster 1 (worker_0)"),
        ("/worker_1/thruster_command.force[0]", "thruster 1 (worker_1)"),
    ]
    j = [p["value"] for p in panels(two, "Plot")["Plot!asv_j"]["paths"]]
    assert j == ["/learning_update.j_estimate", "/learning_update.evaluation_j"]
    assert panels(layout, "3D")["3D!asv_map"]["topics"] is not config["topics"]  # a copy


def test_cli__writes_the_layout_of_w_workers(tmp_path: Path):
    out = tmp_path / "layout.json"
    assert main(["--workers", "2", "-o", str(out)]) == 0
    assert "/worker_1/odom" in panels(json.loads(out.read_text()), "3D")["3D!asv_map"]["topics"]
    with pytest.raises(SystemExit):
        main(["--workers", "0"])


def test_layout_is_installed_to_share():
    setup_py = (LAYOUT_FILE.parents[2] / "setup.py").read_text()
    assert '"share/" + package_name + "/layouts"' in setup_py
    assert 'package_data={package_name: ["layouts/*.json"]}' in setup_py
