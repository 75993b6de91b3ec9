# Preset "paper": the paper's learning run (Cai et al., Algorithm 1): m = 10 episodes per
# update, 13 updates, then one episode of the final policy without exploration.
# ROS --params-file format (see quick.yaml). 131 episodes: about half an hour on 2 cores.
# Learning rate, step limits and exploration: the learner node's defaults (the paper gives
# no alpha; see asv_learner.learner_node_config).
asv_mission:
  ros__parameters:
    preset: paper
asv_learner:
  ros__parameters:
    episodes_per_update: 10
    updates: 13
