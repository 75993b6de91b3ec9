# Default MPC (docs/design.md §4). Missing fields take asv_mpc_controller.mpc_config.MpcConfig's
# defaults (the single source of truth).
horizon: 60
action_coordinates: cartesian
terminal_denominator: measured
slack_weights: [1.0, 5.0, 5.0]
terminal_slack_weights: [1.0, 5.0, 5.0]
delta: 0.001
input_regularization: 0.01  # sum ||f/f_max||^2 weight; 0 = paper (see docs/mpc.md)
