"""asv_sim.gym_env: the freight mission as a registered Gymnasium environment."""

from __future__ import annotations

import math
import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from asv_common.config_io import ConfigError
from asv_model.vessel import PACKAGE_DIR as MODEL_DIR
from asv_sim.gym_env import ENV_ID, AsvFreightEnv
from asv_sim.sim_config import SimulatorConfig
from asv_sim.simulator import Simulator, derive_seed

CONFIG_DIR = MODEL_DIR / "config"

FORWARD = [0.0, 50.0, 50.0, 0.0, 0.0]  # tunnel idle, both azimuths ahead
COMMAND = ([0.0, 50.0, 50.0], [math.pi / 2, 0.0, 0.0])  # the same with the tunnel's angle


#: the checker's advice this environment does not follow, on purpose: the actions are the MPC's
#: command in N and rad (not normalised), positions and velocities have no bounds
ADVICE = (".*symmetric and normalized space", ".*observation space m[a-z]+ value is -?infinity")


def test_env_checker__passes_with_no_warning_but_its_advice_on_units_and_bounds():
    env = AsvFreightEnv(step_cap=5)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any other warning of the checker fails the test
        for message in ADVICE:
            warnings.filterwarnings("ignore", message=message)
        check_env(env, skip_render_check=True)


def test_make__registered_id__any_scenario_and_vessel_file(tmp_path):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text("step_cap: 3\n")
    env = gymnasium.make(f"asv_sim.gym_env:{ENV_ID}", scenario_file=str(scenario))
    assert gymnasium.spec(ENV_ID).entry_point == "asv_sim.gym_env:AsvFreightEnv"
    env.reset(seed=1)
    done = [env.step(FORWARD)[2:4] for _ in range(3)]
    assert done == [(False, False), (False, False), (False, True)]  # the file's step cap
    env.close()
    cybership = AsvFreightEnv(vessel_file=str(CONFIG_DIR / "vessel_cybership2.yaml"))
    default = AsvFreightEnv()
    assert cybership.vessel.mass != default.vessel.mass
    n = cybership.vessel.n_thrusters
    assert cybership.action_space.shape == (n + len(cybership.vessel.azimuth_indices),)
    np.testing.assert_array_equal(cybership.action_space.high[:n], cybership.vessel.f_max)


def test_bad_configuration__refused_with_the_field_named(tmp_path):
    with pytest.raises(ConfigError, match="step_cap"):
        AsvFreightEnv(step_cap=0)
    with pytest.raises(ConfigError, match="seed"):
        AsvFreightEnv(seed=-1)
    with pytest.raises((ConfigError, FileNotFoundError)):
        AsvFreightEnv(scenario_file=str(tmp_path / "missing.yaml"))
    env = AsvFreightEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="5 numbers"):
        env.step([0.0] * 6)
    with pytest.raises(ValueError, match="unknown reset option"):
        env.reset(options={"eta": [0.0, 0.0, 0.0]})


def test_reward_is_minus_the_stage_cost__seeds_and_bounds_are_the_simulators():
    env = AsvFreightEnv(step_cap=4)
    sim = Simulator(env.vessel, env.sim.scenario.config, SimulatorConfig())
    v = env.vessel
    az = list(v.azimuth_indices)
    assert env.action_space.shape == (v.n_thrusters + len(az),) == (5,)
    np.testing.assert_array_equal(env.action_space.low, [*v.f_min, *v.alpha_min[az]])
    np.testing.assert_array_equal(env.action_space.high, [*v.f_max, *v.alpha_max[az]])
    for seed in (7, None):
        obs, info = env.reset(seed=seed)
        state = sim.reset(seed=seed)
        assert info["seed"] == sim.seed and np.array_equal(obs, state.s)
        for _ in range(4):
            obs, reward, terminated, truncated, info = env.step(FORWARD)
            result = sim.step(*COMMAND)
            assert np.array_equal(obs, result.state.s)
            assert reward == -result.stage_cost == -info["breakdown"].total
            assert (terminated, truncated) == (result.terminated, result.truncated)
        assert truncated and info["failed"] and info["breakdown"].terminal > 0.0
    # reset() without a seed: the next episode's seed derived from the base seed, as the node
    obs, info = env.reset()
    assert info["episode"] == 3 and info["seed"] == derive_seed(0, 3)
    seeded = AsvFreightEnv(seed=5)
    assert seeded.reset()[1]["seed"] == derive_seed(5, 1) != derive_seed(0, 1)


def test_action_of__an_mpc_style_command_lands_in_the_action_space():
    env = AsvFreightEnv()
    # angles modulo 2 pi and a tunnel angle off its fixed value, as a solver may return them
    action = env.action_of([10.0, 80.0, 20.0], [0.3, -2 * math.pi, 0.1 + 2 * math.pi])
    assert env.action_space.contains(action)
    np.testing.assert_allclose(action, [10.0, 80.0, 20.0, 0.0, 0.1], atol=1e-12)
    force, alpha = env.split_action(action)
    assert alpha[0] == env.vessel.thrusters[0].alpha  # the tunnel's fixed angle
    with pytest.raises(ValueError, match="3 forces and 3 angles"):
        env.action_of([1.0, 2.0], [0.0, 0.0])
