# The MPC policy's output for state (episode, step): pi_theta(s), the applied action, and the
# policy sensitivity grad_theta pi_theta(s) (paper eq. sensetivity), with solver diagnostics.

std_msgs/Header header
uint32 episode
uint32 step

# Action coordinates of the vectors below:
#   "polar":     [f1 (N), f2 (N), f3 (N), alpha2 (rad), alpha3 (rad)]
#   "cartesian": [f1 (N), f2x (N), f2y (N), f3x (N), f3y (N)] (azimuth thrust in body axes)
string action_coordinates

# pi_theta(s_k) = u0* (length cols)
float64[] policy_action
# a_k = pi_theta(s_k) + exploration noise, projected onto the input bounds (length cols)
float64[] applied_action

# grad_theta pi_theta(s_k), row-major, shape rows x cols = (number of theta) x (action dimension)
float64[] policy_sensitivity
uint32 rows
uint32 cols
# False when the sensitivity could not be computed (failed solve, singular KKT system)
bool sensitivity_valid

# theta used for this solve (order: theta_l[2], theta_eta[3], theta_nu[3], theta_a[3], theta_kappa,
# theta_d, theta_g) and its version (increments on every accepted parameter update)
float64[] theta
uint32 theta_version

uint8 STATUS_SUCCESS=0
uint8 STATUS_NOT_CONVERGED=1
uint8 STATUS_NAN=2
uint8 STATUS_EXCEPTION=3
# Solver outcome; anything but STATUS_SUCCESS means the command came from the failure ladder
uint8 solver_status
# Solver's own return status text (e.g. IPOPT's "Solve_Succeeded")
string solver_message
uint32 iterations
# Wall time of the NLP solve and of the sensitivity computation (s)
float64 solve_time
float64 sensitivity_time

# Source of the published command (ThrusterCommand.SOURCE_*)
uint8 command_source
