# Default freight-mission scenario (docs/design.md §2). Every field is optional: a missing field
# takes the default of asv_model.scenario.ScenarioConfig (the single source of truth); the values
# are spelled out here so the file documents the scenario.
name: default
dt: 0.5
start_pose: [0.0, 0.0, 0.7853981633974483]
start_velocity: [0.4, 0.0, 0.0]
dock_pose: [21.3, 23.3, 8.4]
path_start: [0.0, 0.0]
path_first_control: [10.0, 10.0]
path_lead: 10.0
reference_speed: 0.4
obstacles:
  - {center: [4.928, 7.673], radius: 1.4}
  - {center: [15.319, 7.669], radius: 1.7}
  - {center: [17.150, 17.196], radius: 1.9}
safe_region_a:
  - [-0.51929, 0.85460]
  - [0.51929, -0.85460]
  - [0.85460, 0.51929]
  - [-0.85460, -0.51929]
safe_region_b: [12.8513, 16.1487, 30.8024, -15.3024]
switch_distance: 42.5
dock_tolerance: 0.5
dock_speed_tolerance: 0.05
termination: pose_and_speed
step_cap: 1000
truncation_cost: 10000.0
stage_cost:
  obstacle_weights: [5.0, 8.0, 8.0]
  safe_distance: 1.0
  region_penalty: 10.0
  singularity_rho: 1.0
  singularity_epsilon: 0.001
  singularity_weights: [1.0, 1.0, 1.0]
  force_units: normalised
  continuous_switch: false
disturbance:
  variance: 0.001
  bias: [0.0, 0.0, 0.0]
  bias_frame: body
