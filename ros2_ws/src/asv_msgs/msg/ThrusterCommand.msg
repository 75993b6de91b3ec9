# Thruster command a_k = [f, alpha] answering the VesselState with the same (episode, step).

# stamp: time the command was computed (sim time in lockstep, wall time otherwise)
std_msgs/Header header

# Episode id and step k of the VesselState this command answers
uint32 episode
uint32 step

# f = [f1 bow tunnel, f2 aft starboard azimuth, f3 aft port azimuth] (N)
float64[3] force
# alpha = [alpha1 (fixed, pi/2 for the tunnel), alpha2, alpha3] (rad)
float64[3] azimuth

uint8 SOURCE_MPC=0
uint8 SOURCE_SHIFTED_PLAN=1
uint8 SOURCE_ZERO_THRUST=2
# Where the command comes from: the MPC solution, the failure ladder's shifted previous plan, or zero thrust
uint8 source
