"""asv_sim: Vessel simulator (the "real system"): 3-DOF ASV dynamics, disturbances,
RL stage cost, lockstep and real-time stepping.
"""
