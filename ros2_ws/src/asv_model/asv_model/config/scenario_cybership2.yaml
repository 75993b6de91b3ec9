# The default freight mission scaled to CyberShip II (config/vessel_cybership2.yaml: L = 1.255 m,
# m = 23.8 kg, r0 = 0.7 m, azimuths of 2 N), for use with that vessel file (README, "CyberShip
# II"). Derived from scenario_default.yaml (the 7.62 m, 6 t vessel), checked by
# asv_model/test/test_scenario_cybership2.py:
# - lengths x k = 1.255 / 7.62 = 0.16470 (start, path, dock, S's b, projection window);
#   headings and S's unit normals unchanged;
# - speeds x sqrt(k) = 0.40583 (Froude): start and reference speed 0.4 -> 0.16233 m/s, the
#   docking speed tolerance 0.05 -> 0.020292 m/s; dt stays 0.5 s (CyberShip II is not
#   Froude-similar: the time constants of M^-1 D are 1.6, 36, 39 s against the default's
#   3.6, 14, 28 s, not 0.41 x those, and 1.6 s is well within RK4 at 0.5 s);
# - obstacles: radii x k, each centre moved along the path normal so that the path keeps the
#   default's clearance 1.15 (r_n + r0) with this vessel's r0 = 0.7 m (the scaled centres alone
#   would put the path inside r_n + r0: r0 is 0.7 m, not 1.0 m x k);
# - switch distance d: the value at which the switch happens at the same point of the path as
#   in the default (||eta - eta_d||^2 mixes m^2 and rad^2: 6.42^2 k^2 + 1.124^2); the dock
#   tolerance d_error 0.05: 0.224 m (18 % of L; default 0.71 m, 9 %) or 12.8 deg (default
#   40 deg). 0.5 k^2 = 0.0136 would keep the position part but ask for 6.7 deg, which this
#   MPC does not reach reliably on so agile a vessel (its heading is weighed only at the
#   horizon's end; measured: seeds 0-7, 2 not docked in 500 steps; with 0.05 seeds 0-9 dock);
# - xi = rho / (eps + det(T W^-1 T^T)): T's yaw row is in metres, the lever arms are 1/7 of the
#   default vessel's, so rho and eps are divided by 7^2 = 49 (xi(alpha) as on the default);
# - disturbance variance x (2 N / 200 N)^2, the ratio of the azimuths' f_max.
# Costs in RL units (truncation cost, region penalty, obstacle weights c_n, d_s) are unchanged.
name: cybership2
dt: 0.5
start_pose: [0.0, 0.0, 0.7853981633974483]
start_velocity: [0.16233, 0.0, 0.0]
dock_pose: [3.50807, 3.83747, 8.4]
path_start: [0.0, 0.0]
path_first_control: [1.64698, 1.64698]
path_lead: 1.64698
reference_speed: 0.16233
projection_window: 0.82349
obstacles:
  - {center: [0.4509, 1.7626], radius: 0.2306}
  - {center: [2.8700, 0.7546], radius: 0.2800}
  - {center: [2.3937, 3.2718], radius: 0.3129}
safe_region_a:
  - [-0.51929, 0.85460]
  - [0.51929, -0.85460]
  - [0.85460, 0.51929]
  - [-0.85460, -0.51929]
safe_region_b: [2.11659, 2.65966, 5.0731, -2.52028]
switch_distance: 2.3824
dock_tolerance: 0.05
dock_speed_tolerance: 0.020292
termination: pose_and_speed
step_cap: 1000
truncation_cost: 10000.0
stage_cost:
  obstacle_weights: [5.0, 8.0, 8.0]
  safe_distance: 1.0
  region_penalty: 10.0
  singularity_rho: 0.020408
  singularity_epsilon: 2.0408e-05
  singularity_weights: [1.0, 1.0, 1.0]
  force_units: normalised
  continuous_switch: false
disturbance:
  variance: 1.0e-07
  bias: [0.0, 0.0, 0.0]
  bias_frame: body
