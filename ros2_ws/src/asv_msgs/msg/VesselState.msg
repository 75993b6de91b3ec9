# Vessel state s_k = [eta, nu], published by the simulator after every step and on reset.
# Frame: NED (x north, y east, psi clockwise from north). SI units throughout.

# stamp: simulated time in lockstep mode (also on /clock), wall time in real-time mode; frame_id "ned"
std_msgs/Header header

# Episode id: increments on every reset; every message of an episode carries it
uint32 episode
# Step k: number of transitions since the reset (0 = initial state)
uint32 step

# eta = [x (m), y (m), psi (rad, wrapped to (-pi, pi])]
float64[3] eta
# nu = [u surge (m/s), v sway (m/s), r yaw rate (rad/s)], body frame
float64[3] nu

# RL stage cost L(s_{k-1}, a_{k-1}) of the transition that produced this state (paper eq. rl cost),
# including the truncation terminal cost when truncated is true; 0 at step 0
float64 stage_cost

uint8 MODE_PATH_FOLLOWING=0
uint8 MODE_DOCKING=1
# Mode of this state: docking when ||eta - eta_d||^2 <= d (wrapped heading), else path following
uint8 mode

# Episode over (terminated or truncated): no further command is answered in this episode
bool done
# Docked: ||eta - eta_d||^2 <= d_error (and ||nu|| <= speed tolerance unless pose-only termination)
bool terminated
# Step cap reached: failed episode
bool truncated

# Safety of this state, from the scenario's geometry: min over the obstacles of
# ||p - o_n|| / (r_n + r0) (< 1 is a collision), and whether p lies in the safe docking region S
float64 clearance
bool in_safe_region

# Real-time mode only: no fresh command within the watchdog timeout, zero thrust was applied
bool watchdog_active
# The command for the last transition was rejected (NaN/inf or wrong step); zero thrust was applied
bool command_rejected
# The command for the last transition was clipped to the thruster bounds
bool command_clipped

# Thruster forces f (N) and azimuth angles alpha (rad) actually applied in the last transition
float64[3] applied_force
float64[3] applied_azimuth
