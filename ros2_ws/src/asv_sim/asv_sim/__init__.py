"""asv_sim: Vessel simulator (the "real system"): steps the 3-DOF ASV dynamics of asv_model
with disturbances, computes its RL stage cost, lockstep and real-time stepping.
"""
