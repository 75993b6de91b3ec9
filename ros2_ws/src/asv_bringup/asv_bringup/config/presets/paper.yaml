# Preset "paper": the paper's Algorithm 1 as written -- m = 10 exploring episodes per update,
# LSTD critic (eq. lstdq_1) and the compatible DPG in the paper's form (Psi = grad pi e, metric
# grad pi grad pi^T; estimator lstd_dpg), 13 updates -- with the same safe step and evaluation
# as the other presets (4 evaluation seeds). Exploration: thrust magnitude and azimuth angle
# noise (the learner node's defaults). 13 x 14 + 5 = 187 episodes. Named "paper_lstd" before
# 2026-12-22. The compatible DPG with the exploration it used (issue 24): paper_whitened.
# ROS --params-file format (see quick.yaml).
asv_mission:
  ros__parameters:
    preset: paper
asv_learner:
  ros__parameters:
    estimator: lstd_dpg
    episodes_per_update: 10
    updates: 13
