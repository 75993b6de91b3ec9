# Preset "quick": the default of ./asv mission — the whole pipeline in a few minutes.
# ROS --params-file format: one section per node; a node reads its own section. Only what
# differs from the nodes' defaults is stated (the defaults live in each node's config
# dataclass); the run's config.yaml has every parameter resolved.
#
# 3 updates x 2 episodes, full-length episodes of the default scenario (step cap 1000, so
# the vessel docks and Figs. 2-7 show a whole mission), then one episode of the final policy
# without exploration: 7 episodes of ~180-230 steps at ~30-60 ms per MPC step.
# Learning rate, step limits and exploration: the learner node's defaults (alpha = 1e-3,
# max_relative_change 0.1 per update, exploration std 5 % of each input's range).
asv_mission:
  ros__parameters:
    preset: quick
asv_learner:
  ros__parameters:
    episodes_per_update: 2
    updates: 3
