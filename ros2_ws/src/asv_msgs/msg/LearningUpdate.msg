# One learning update of the MPC-LSTD-based DPG (paper Algorithm 1), published by the learner.

std_msgs/Header header

# Index of this update (1 = first update after theta_0)
uint32 update_index
# Number of episodes m in the batch and their closed-loop costs J (paper eq. J)
uint32 episodes
float64[] episode_costs
# Mean J over the batch (the performance estimate of theta_before)
float64 j_estimate

# Policy-gradient estimate grad_theta J (paper eq. new_theta, before the step size) and its 2-norm
float64[] gradient
float64 gradient_norm

# theta before and after the (projected) update; learning rate alpha used
float64[] theta_before
float64[] theta_after
float64 learning_rate

# Transitions used, and excluded (failed solve, gap, duplicate)
uint32 transitions_used
uint32 transitions_excluded

# Condition numbers of the LSTD systems for v (eq. lstdq_1) and w (eq. lstdq_2)
float64 critic_v_condition
float64 critic_w_condition
