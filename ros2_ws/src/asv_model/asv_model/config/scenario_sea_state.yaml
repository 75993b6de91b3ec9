# Sea state (issue 23): the default scenario, where conditions vary per episode seed and the
# MPC's model is wrong (docs/simulator.md "Sea state"). Fields not given take the default
# scenario's values (asv_model.scenario.ScenarioConfig); the default scenario stays the paper's.
#
# - Start pose A drawn per seed uniformly in start_pose +- start_pose_spread:
#   x, y within +- 2 m of (0, 0), heading within +- 0.3 rad of pi/4.
# - A current force of 4 N fixed in NED (not in the MPC's model), its direction drawn per
#   seed uniformly within 2.214 +- 0.524 rad (towards south-east, +- 30 deg): the force of a
#   ~0.016 m/s current through the hull's surge drag d11 = 243.6 N s/m (5 mm/s in sway,
#   d22 = 805 N s/m).
# - A first-order Gauss-Markov force per NED axis (wave drift / gusts): std 3 N in x and y,
#   1 N m in yaw, correlation time 30 s (a = exp(-0.5 / 30) per step).
# - The paper's white noise N(0, 1e-3 I) per step on top.
# Tuned only to the issue's two bars at theta_0 (benchmarks/sea_state_check.py, 20 seeds):
# docked 20/20, CV of J 5.9 % (a first draft with +- 1 m, +- 0.2 rad and 2 N gave CV 4.0 %).
name: sea_state
start_pose_spread: [2.0, 2.0, 0.3]
disturbance:
  variance: 0.001
  bias: [0.0, 0.0, 0.0]
  bias_frame: body
  current_force: 4.0
  current_direction: 2.214
  current_sector: 0.524
  gauss_markov_std: [3.0, 3.0, 1.0]
  gauss_markov_time: 30.0
