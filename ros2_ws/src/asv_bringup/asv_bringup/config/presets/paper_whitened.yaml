# Preset "paper_whitened": the paper's Algorithm 1 (m = 10 exploring episodes per update, LSTD
# critic, 13 updates) with the compatible DPG made right for the exploration it used
# (docs/learning.md, "Compatible DPG with the exploration it used"): zero-mean, unclipped
# Gaussian noise on the Cartesian action with a known covariance Sigma_k per step
# (exploration.space gaussian), and the whitened form Psi = grad pi Sigma_k^+ e_k with the
# metric grad pi Sigma_k^+ grad pi^T (dpg_form whitened). 13 x 14 + 5 = 187 episodes.
# ROS --params-file format (see quick.yaml).
asv_mission:
  ros__parameters:
    preset: paper_whitened
asv_learner:
  ros__parameters:
    estimator: lstd_dpg
    episodes_per_update: 10
    updates: 13
    learning:
      dpg_form: whitened
      exploration:
        space: gaussian
