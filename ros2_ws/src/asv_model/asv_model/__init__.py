"""asv_model: the ASV domain model, ROS-free: the vessel (its YAML), the scenario (mission
geometry, its YAML), the one dynamics definition and the RL stage cost. The simulator
(asv_sim) and the MPC controller (asv_mpc_controller) both build on this one model.
"""
