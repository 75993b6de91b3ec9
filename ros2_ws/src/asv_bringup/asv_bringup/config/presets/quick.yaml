# Preset "quick": the default of ./asv mission -- the whole pipeline in about two minutes.
# ROS --params-file format: one section per node; a node reads its own section. Only what
# differs from the nodes' defaults is stated (the defaults live in each node's config
# dataclass); the run's config.yaml has every parameter resolved.
#
# Full-length episodes of the default scenario (step cap 1000: the vessel docks and Figs. 2-7
# show a whole mission): an evaluation of theta_0 on 2 evaluation seeds, then 2 updates of 2
# antithetic pairs each, every step checked for safety and evaluated on the same 2 seeds, then
# one episode of the final policy: 2 + 2 x (4 + 2) + 1 = 15 episodes of ~180-230 steps.
# The default estimator and step rule otherwise (see asv_learner.learner_node_config).
asv_mission:
  ros__parameters:
    preset: quick
asv_learner:
  ros__parameters:
    perturbation_pairs: 2
    evaluation_episodes: 2
    updates: 2
