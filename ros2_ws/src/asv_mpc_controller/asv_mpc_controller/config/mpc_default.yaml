# Default MPC (docs/design.md §4). Missing fields take asv_mpc_controller.mpc_config.MpcConfig's
# defaults (the single source of truth). Force constants (force_scale_fraction,
# direction_epsilon_fraction, sector_epsilon_fraction, initial_guess_force_fraction) are
# fractions of the vessel's f_max, resolved per vessel; the former newton fields (force_scale,
# direction_epsilon, sector_epsilon, initial_guess_force) are refused with the new name.
horizon: 60
action_coordinates: cartesian
terminal_denominator: measured
slack_weights: [1.0, 5.0, 5.0]
terminal_slack_weights: [1.0, 5.0, 5.0]
delta: 0.001
input_regularization: 0.01  # sum ||f/f_max||^2 weight; 0 = paper (see docs/mpc.md)
