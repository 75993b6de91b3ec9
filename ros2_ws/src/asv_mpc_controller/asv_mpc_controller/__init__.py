"""asv_mpc_controller: Parametrised MPC policy pi_theta and its sensitivity
grad_theta pi_theta, as a ROS node publishing thruster commands.
"""
