"""asv_learner: LSTD-based compatible deterministic policy gradient learner that
updates the MPC parameters theta.
"""
