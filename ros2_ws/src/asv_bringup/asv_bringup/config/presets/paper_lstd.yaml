# Preset "paper_lstd": the paper's Algorithm 1 as written -- m = 10 exploring episodes per
# update, LSTD critic and compatible DPG (estimator lstd_dpg), 13 updates -- with the same
# safe step and evaluation as the default (4 evaluation seeds). Exploration: thrust magnitude
# and azimuth angle noise (the learner node's defaults). 13 x 14 + 5 = 187 episodes.
# ROS --params-file format (see quick.yaml).
asv_mission:
  ros__parameters:
    preset: paper_lstd
asv_learner:
  ros__parameters:
    estimator: lstd_dpg
    episodes_per_update: 10
    updates: 13
