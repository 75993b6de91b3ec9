# The default scenario with a constant current-like force of a few newtons fixed in NED
# (docs/design.md §1): gives the MPC's theta_a a model mismatch to learn to compensate.
name: current
disturbance:
  variance: 0.001
  bias: [-3.0, 4.0, 0.0]
  bias_frame: ned
