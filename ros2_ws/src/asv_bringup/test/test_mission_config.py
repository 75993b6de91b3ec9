"""Presets and their resolution to a run's config.yaml (no ROS graph needed)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import yaml

from asv_bringup import mission, mission_prepare
from asv_bringup.params_file import (
    flatten,
    given_values,
    nest,
    parse_override,
    read_params_file,
    write_params_file,
)
from asv_bringup.presets import (
    MISSION_NODE,
    NODE_PARAMETERS,
    NODES,
    MissionConfig,
    preset_path,
    start_order,
)
from asv_bringup.resolution import resolve
from asv_bringup.run_folder import create_run_folder
from asv_common.config_io import ConfigError
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_mpc_controller.theta import THETA_0
from asv_sim.sim_config import SimulatorConfig


def resolved(preset: str, overrides=()):
    path = preset_path(preset)
    return resolve(
        given_values(path, list(overrides)), base=path.parent, run_specific={}, inputs_dir=None
    )


def test_presets__say_what_they_run__estimators_and_budgets():
    names = ("quick", "parameter_space", "paper", "paper_whitened")
    quick, paper, lstd, whitened = (resolved(n) for n in names)
    assert [r.mission.preset for r in (quick, paper, lstd, whitened)] == list(names)
    q, p, pl, pw = (r.params["asv_learner"] for r in (quick, paper, lstd, whitened))
    assert (q["perturbation_pairs"], q["evaluation_episodes"], q["updates"]) == (2, 2, 2)
    assert q["estimator"] == p["estimator"] == "parameter_space"
    assert (p["perturbation_pairs"], p["updates"]) == (6, 13)
    assert (pl["estimator"], pl["episodes_per_update"], pl["updates"]) == ("lstd_dpg", 10, 13)
    # the one named after the paper runs its algorithm: LSTD-DPG in the paper's form
    assert (pl["learning.dpg_form"], pl["learning.exploration.space"]) == ("paper", "physical")
    assert {k: v for k, v in pw.items() if not k.startswith("learning.")} == {
        k: v for k, v in pl.items() if not k.startswith("learning.")
    }
    assert (pw["learning.dpg_form"], pw["learning.exploration.space"]) == ("whitened", "gaussian")
    # everything else is the learner node's defaults
    defaults = LearnerNodeConfig()
    assert q["learning_rate"] == p["learning_rate"] == pl["learning_rate"] == defaults.learning_rate
    assert q["trust_region"] == p["trust_region"] == defaults.trust_region
    assert q["final_evaluation"] is True and q["safe_updates"] is True
    # the core learning config, nested: dotted parameters (learning: {...} in a params file)
    assert q["learning.gamma"] == defaults.learning.gamma == 1.0
    assert q["learning.averaging"] == "pooled"


def test_resolve__keeps_every_node_config_typed_and_equal_to_its_params():
    res = resolved("parameter_space", [("asv_simulator", "state_topic", "/boat/state")])
    assert set(res.configs) == {n.name for n in NODES}
    assert isinstance(res.learner, LearnerNodeConfig) and res.learner.updates == 13
    assert isinstance(res.simulator, SimulatorConfig)
    assert res.simulator.state_topic == res.params["asv_simulator"]["state_topic"] == "/boat/state"
    assert list(res.recorder.topics) == res.params["asv_recorder"]["topics"]
    assert res.bridge.port == res.params["asv_foxglove_bridge"]["port"]
    # each typed config is the one its node builds from those parameters
    for spec in NODES:
        assert NODE_PARAMETERS[spec.name].check(res.params[spec.name]) == res.configs[spec.name]


def test_resolve__fills_every_declared_parameter_with_its_default():
    params = resolved("quick").params
    assert set(params) == {MISSION_NODE, *(n.name for n in NODES)}
    sim = params["asv_simulator"]
    assert sim["substeps"] == SimulatorConfig().substeps and sim["mode"] == "lockstep"
    ctrl = params["asv_mpc_controller"]
    assert ctrl["exploration.enabled"] is False
    flat_theta = [v for name in ("theta_l", "theta_eta", "theta_nu") for v in ctrl[name]]
    assert flat_theta == list(THETA_0[:8])
    # "" (shipped default) is resolved to the file that is loaded
    assert Path(sim["scenario_file"]).name == "scenario_default.yaml"
    assert Path(ctrl["mpc_file"]).name == "mpc_default.yaml"


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (("asv_learner", "updatez", 3), "asv_learner: unknown parameter(s) ['updatez']"),
        (
            ("asv_learner", "ridge", 1e-3),
            "asv_learner: renamed parameter(s): ridge -> learning.ridge",
        ),
        (("asv_learner", "learning.gamma", 1.5), "asv_learner: learning: gamma: must be in (0, 1]"),
        (("asv_learner", "updates", 0), "asv_learner"),
        (("asv_simulator", "substeps", "four"), "asv_simulator: substeps"),
        (("asv_learner", "theta_g", [3.5]), "asv_learner: theta: theta_g = 3.5 outside"),
        (("asv_learner", "theta_l", [1.0]), "asv_learner: theta"),
        (("asv_mpc_controller", "theta_g", [0.9]), "derived from asv_learner.theta_g"),
        (("asv_simulator", "scenario_file", "no_such.yaml"), "asv_simulator.scenario_file"),
        (("asv_nobody", "x", 1), "unknown node"),
        ((MISSION_NODE, "stall_timeout", -1.0), "stall_timeout"),
    ],
)
def test_resolve__bad_values__name_node_and_parameter(override, message):
    with pytest.raises(ConfigError, match=None) as info:
        resolved("quick", [override])
    assert message in str(info.value)


def test_params_file__roundtrip_and_rcl_layout(tmp_path, ros_domain_id):
    params = resolved("quick").params
    path = write_params_file(tmp_path / "c.yaml", params, "header line")
    text = path.read_text()
    assert text.startswith("# header line\n")
    doc = yaml.safe_load(text)
    # the worker nodes' sections apply in every namespace (rcl: a plain key only in the root)
    ctrl = doc["/**/asv_mpc_controller"]["ros__parameters"]
    assert ctrl["exploration"]["std_fraction"] == 0.05
    assert "asv_learner" in doc and "asv_recorder" in doc
    assert read_params_file(path) == params
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    context = Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context)
    try:
        for namespace in ("/", "/worker_3"):
            node = Node(
                "asv_mpc_controller",
                namespace=namespace,
                context=context,
                automatically_declare_parameters_from_overrides=True,
            )
            assert node.get_parameter("exploration.std_fraction").value == 0.05, namespace
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_params_file__a_plain_and_a_wildcard_section_are_one_node(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(
        yaml.safe_dump(
            {
                "/**/asv_simulator": {"ros__parameters": {"seed": 4}},
                "asv_learner": {"ros__parameters": {"seed": 4}},
            }
        )
    )
    assert read_params_file(path) == {"asv_simulator": {"seed": 4}, "asv_learner": {"seed": 4}}
    path.write_text(
        yaml.safe_dump(
            {
                "/**/asv_simulator": {"ros__parameters": {"seed": 4}},
                "asv_simulator": {"ros__parameters": {"seed": 5}},
            }
        )
    )
    with pytest.raises(ConfigError, match="two sections for node 'asv_simulator'"):
        read_params_file(path)


def test_params_file__rejects_unknown_sections(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"asv_simulatr": {"ros__parameters": {}}}))
    with pytest.raises(ConfigError, match="unknown node section 'asv_simulatr'"):
        read_params_file(path)
    path.write_text(yaml.safe_dump({"asv_simulator": {"parameters": {}}}))
    with pytest.raises(ConfigError, match="ros__parameters"):
        read_params_file(path)


def test_flatten_nest__inverse():
    tree = {"a": 1, "exploration": {"enabled": True, "deep": {"x": [1.0]}}}
    flat = flatten(tree)
    assert flat == {"a": 1, "exploration.enabled": True, "exploration.deep.x": [1.0]}
    assert nest(flat) == tree


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("asv_learner.updates=2", ("asv_learner", "updates", 2)),
        ("asv_mpc_controller.theta_g=[0.3]", ("asv_mpc_controller", "theta_g", [0.3])),
        ("asv_mpc_controller.exploration.seed=4", ("asv_mpc_controller", "exploration.seed", 4)),
        ("asv_recorder.compression=zstd", ("asv_recorder", "compression", "zstd")),
    ],
)
def test_parse_override(text, expected):
    assert parse_override(text) == expected


@pytest.mark.parametrize("text", ["updates=2", "asv_learner.updates", "=3", "asv_learner.=1"])
def test_parse_override__malformed(text):
    with pytest.raises(ConfigError, match="NODE.PARAM=VALUE"):
        parse_override(text)


def test_unknown_preset__lists_the_known_ones():
    with pytest.raises(ConfigError, match="known: paper, paper_whitened, parameter_space, quick"):
        preset_path("fast")


def test_prepare_run__run_specific_values_and_copied_inputs(tmp_path):
    scenario = tmp_path / "my_scenario.yaml"
    scenario.write_text("step_cap: 7\n")
    args = mission.parse_args(
        ["--runs-dir", str(tmp_path / "runs"), "--seed", "5", "--scenario", str(scenario),
         "--set", "asv_learner.updates=1", "--stall-timeout", "9"]
    )  # fmt: skip
    folder, res = mission.prepare(args)
    assert folder.path.parent == (tmp_path / "runs").resolve()
    assert folder.path.name.endswith("Z-quick")
    params = read_params_file(folder.config)
    assert params == res.params
    assert params["asv_recorder"]["run_dir"] == str(folder.episodes)
    assert params["asv_learner"]["checkpoint_path"] == str(folder.checkpoint)
    assert params["asv_learner"]["exit_when_done"] is True
    assert params["asv_learner"]["updates"] == 1
    assert params["asv_simulator"]["seed"] == params["asv_learner"]["seed"] == 5
    assert params[MISSION_NODE]["stall_timeout"] == 9.0
    copied = Path(params["asv_simulator"]["scenario_file"])
    assert copied.parent == folder.inputs and copied.read_text() == "step_cap: 7\n"
    assert params["asv_mpc_controller"]["scenario_file"] == str(copied)
    assert res.inputs[str(copied)] == str(scenario.resolve())


def test_resolve__the_learner_owns_theta_0_and_the_controllers_start_from_it():
    """theta_0 is stated on the learner; the controllers' theta is derived from it (a run's
    config.yaml, which lists both, resolves again); a different controller theta is refused."""
    params = resolved("quick", [("asv_learner", "theta_g", [0.9])]).params
    assert params["asv_learner"]["theta_g"] == params["asv_mpc_controller"]["theta_g"] == [0.9]
    assert params["asv_learner"]["theta_d"] == [float(THETA_0[-2])]  # the rest: THETA_0
    again = resolved(
        "quick", [(node, "theta_g", [0.9]) for node in params if "theta_g" in params[node]]
    )
    assert again.params == params
    with pytest.raises(ConfigError, match=r"asv_mpc_controller.theta_g: derived from asv_learner"):
        resolved("quick", [("asv_mpc_controller", "theta_g", [0.9])])


def test_resolve__the_learner_takes_the_controllers_vessel_and_refuses_another(tmp_path):
    vessel = tmp_path / "my_vessel.yaml"
    shutil.copyfile(Path(resolved("quick").params["asv_mpc_controller"]["vessel_file"]), vessel)
    params = resolved("quick", [("asv_mpc_controller", "vessel_file", str(vessel))]).params
    assert params["asv_learner"]["vessel_file"] == params["asv_mpc_controller"]["vessel_file"]
    assert params["asv_learner"]["vessel_file"] == str(vessel.resolve())
    with pytest.raises(ConfigError, match="asv_learner.vessel_file .* is not asv_mpc_controller"):
        resolved("quick", [("asv_learner", "vessel_file", str(vessel))])


def test_prepare_run__bad_config_creates_no_folder(tmp_path):
    runs = tmp_path / "runs"
    with pytest.raises(ConfigError):
        mission_prepare.prepare_run(runs_dir=runs, overrides=[("asv_learner", "updates", -1)])
    assert not runs.exists()
    assert mission.main(["--runs-dir", str(runs), "--set", "asv_learner.nope=1"]) == 2
    assert not runs.exists()


def test_prepare_run__percent_in_folder_is_escaped_for_the_recorder(tmp_path):
    runs = tmp_path / "100%"
    folder, res = mission_prepare.prepare_run(runs_dir=runs)
    assert res.params["asv_recorder"]["run_dir"] == str(folder.episodes).replace("%", "%%")


def test_run_folder__unique_names_and_status(tmp_path):
    a = create_run_folder(tmp_path, "quick", now=0.0)
    b = create_run_folder(tmp_path, "quick", now=0.0)
    assert a.path.name == "19700101T000000Z-quick" and b.path.name == a.path.name + "-1"
    assert a.logs.is_dir() and a.ros_logs.is_dir()
    a.write_status("running", preset="quick")
    doc = a.write_status("completed", reason="done")
    assert doc["status"] == "completed" and doc["preset"] == "quick" and doc["reason"] == "done"
    assert a.read_status() == doc
    with pytest.raises(ValueError):
        a.write_status("finished")


def test_start_order__the_bridge_only_with_live_after_the_recorder():
    def order(**fields):
        return [(s.name, ns) for s, ns in start_order(MissionConfig(**fields))]

    assert order(workers=1) == [
        ("asv_recorder", "/"),
        ("asv_simulator", "/"),
        ("asv_mpc_controller", "/"),
        ("asv_learner", "/"),
    ]
    assert order(workers=2, live=True) == [
        ("asv_recorder", "/"),
        ("asv_foxglove_bridge", "/"),
        ("asv_simulator", "/worker_0"),
        ("asv_mpc_controller", "/worker_0"),
        ("asv_simulator", "/worker_1"),
        ("asv_mpc_controller", "/worker_1"),
        ("asv_learner", "/"),
    ]


def test_live__flag_url_workers_and_the_runs_layout(tmp_path):
    args = mission.parse_args(["--runs-dir", str(tmp_path), "--live", "--workers", "2"])
    folder, res = mission.prepare(args)
    params = read_params_file(folder.config)
    assert params[MISSION_NODE]["live"] is True
    bridge = params["asv_foxglove_bridge"]
    assert bridge["workers"] == ["/worker_0", "/worker_1"]  # derived from W, like the recorder's
    assert (bridge["host"], bridge["port"]) == ("127.0.0.1", 8765)
    assert mission_prepare.live_url(res) == "ws://127.0.0.1:8765"
    layout = mission_prepare.write_live_layout(folder, res)
    assert layout == folder.path / "foxglove_layout.json"
    topics = yaml.safe_load(layout.read_text())["configById"]["3D!asv_map"]["topics"]
    assert "/worker_0/odom" in topics and "/worker_1/odom" in topics and "/odom" not in topics
    off = mission.prepare(mission.parse_args(["--runs-dir", str(tmp_path / "off")]))[1]
    assert off.mission.live is False and "asv_foxglove_bridge" in off.params  # its section too


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("asv_foxglove_bridge.port=70000", r"asv_foxglove_bridge: port: must be in \[0, 65535\]"),
        ("asv_foxglove_bridge.workers=[/elsewhere]", "derived from asv_mission.workers"),
    ],
)
def test_live__bad_bridge_parameters_fail_before_anything_starts(override, message):
    with pytest.raises(ConfigError, match=message):
        resolved("quick", [parse_override(override)])


def test_resolve__whole_numbers_for_doubles_are_written_as_doubles(tmp_path, ros_domain_id):
    """``--set asv_simulator.diagnostics_period=0`` is YAML's integer 0: the params file must
    carry 0.0, or rcl refuses it for the DOUBLE parameter and the node exits at start."""
    params = resolved(
        "quick",
        [
            ("asv_simulator", "diagnostics_period", 0),
            ("asv_learner", "theta_g", [1]),
            ("asv_learner", "updates", 3),  # an int parameter stays an int
        ],
    ).params
    assert params["asv_simulator"]["diagnostics_period"] == 0.0
    assert isinstance(params["asv_simulator"]["diagnostics_period"], float)
    for node in ("asv_learner", "asv_mpc_controller"):  # theta_0, and the controllers' theta
        assert params[node]["theta_g"] == [1.0]
        assert isinstance(params[node]["theta_g"][0], float)
    assert params["asv_learner"]["updates"] == 3 and isinstance(
        params["asv_learner"]["updates"], int
    )
    path = write_params_file(tmp_path / "c.yaml", params, "header")
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    context = Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context)
    try:
        node = Node(
            "asv_simulator", context=context, automatically_declare_parameters_from_overrides=True
        )
        assert node.get_parameter("diagnostics_period").value == 0.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
