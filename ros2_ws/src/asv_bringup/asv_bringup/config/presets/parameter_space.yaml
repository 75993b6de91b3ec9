# Preset "parameter_space": the paper's schedule (Cai et al., Algorithm 1: 13 updates) with the
# learner's default gradient estimator, not the paper's: per update 6 antithetic pairs of
# perturbed theta (12 episodes, no action noise), the step (trust region 0.2 in normalised
# theta) checked for safety and evaluated on 4 fixed evaluation seeds; an evaluation of theta_0
# first and one episode of the final policy last: 13 x 16 + 5 = 213 episodes (more when a step
# is shortened). Named "paper" before 2026-12-22; the paper's own estimator is preset "paper". ROS --params-file format (see quick.yaml).
asv_mission:
  ros__parameters:
    preset: parameter_space
asv_learner:
  ros__parameters:
    updates: 13
