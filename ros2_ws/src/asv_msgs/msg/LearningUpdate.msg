# One learning update (paper Algorithm 1 with a choice of gradient estimator), published by the
# learner after the update's theta passed (or failed) its safety evaluation.

std_msgs/Header header

# Index of this update (1 = first update after theta_0)
uint32 update_index
# Gradient estimator: "parameter_space" (antithetic theta perturbations) or "lstd_dpg" (paper)
string estimator
# Number of episodes in the batch and their closed-loop costs J (paper eq. J), with their
# perturbation or exploration: noisy, not the performance of theta (see evaluation_j)
uint32 episodes
float64[] episode_costs
# Mean J over the batch
float64 j_estimate

# Policy-gradient estimate grad_theta J (paper eq. new_theta, before the step size) and its 2-norm
float64[] gradient
float64 gradient_norm
# The same gradient in normalised coordinates z = (theta - theta_0) / scale, where the step is taken
float64[] gradient_normalized

# theta before and after the (projected) update; learning rate alpha used
float64[] theta_before
float64[] theta_after
float64 learning_rate

# Share of the proposed step taken: 1 (safe), 0.5, 0.25, ... (shortened), 0 (rejected: theta kept)
float64 step_scale
# Safety verdict: "passed", "shortened: <why>", "rejected: <why>" or "off"
string safety
# Exploration-free evaluation of theta_after on the fixed evaluation seeds (the learning curve):
# J per episode and mean, min clearance ||p - o_n|| / (r_n + r0), docking steps outside S
float64[] evaluation_costs
float64 evaluation_j
float64 evaluation_min_clearance
uint32 evaluation_docking_steps_outside_s

# Transitions used, and excluded (failed solve, gap, duplicate)
uint32 transitions_used
uint32 transitions_excluded

# Condition numbers of the LSTD systems for v (eq. lstdq_1) and w (eq. lstdq_2)
float64 critic_v_condition
float64 critic_w_condition
