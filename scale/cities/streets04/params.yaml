# City streets04 of the city-size study: 4 streets in 100 m x 100 m. Written by scale/dvc.yaml's configure@streets04 from ../params.yaml and scale/params.yaml; edit those, not this file.
data:
  source: simulate
  kitti:
    root: data/kitti
    map: '00'
    query: '00'
    map_frames: 0
    revisit_gap_s: 30.0
    revisit_m: 5.0
    map_spacing_m: 1.0
    odometry: kiss-icp
    voxel_size_m: 1.0
    beams: 64
    elevation_deg:
    - -24.9
    - 2.0
    azimuth_steps: 2083
    min_range_m: 2.5
    max_range_m: 120.0
    mount_height_m: 1.73
world:
  seed: 0
  streets: 4
  streets_x: 0
  size_m: 100.0
  road_width_m: 9.0
  sidewalk_width_m: 3.0
  curb_height_m: 0.15
  building_height_m:
  - 6.0
  - 30.0
  buildings_per_100m: 9.0
  trees_per_100m: 7.0
  furniture_per_100m: 8.0
  parked_cars_per_100m: 4.0
  roadway_obstacles_per_100m: 6.0
  roadway_obstacle_lateral_m:
  - -1.0
  - 2.1
  texture_px: 128
robot:
  body_length_m: 0.8
  body_width_m: 0.5
  body_height_m: 0.2
  body_mass_kg: 20.0
  wheel_radius_m: 0.15
  wheel_width_m: 0.1
  wheel_mass_kg: 1.5
  wheel_friction: 1.0
  motor_force_nm: 60.0
lidar:
  beams: 16
  elevation_deg:
  - -15.0
  - 15.0
  azimuth_steps: 360
  min_range_m: 0.1
  max_range_m: 30.0
  rate_hz: 10.0
  mount_height_m: 0.3
  num_threads: 1
  min_reflectivity: 0.05
  intensity_saturation_m: 5.0
camera:
  width_px: 224
  height_px: 224
  hfov_deg: 57.0
  near_m: 0.05
  far_m: 80.0
  depth_min_m: 0.4
  depth_max_m: 40.0
  mount_height_m: 0.15
  shadows: true
controller:
  cruise_speed_mps: 1.5
  threshold_m: 1.0
  avoid_gain: 40.0
  fade_gain: 50.0
  brake_gain: 0.6
  line_gain_lateral: 0.8
  line_gain_heading: 2.0
  max_turn_rate_rps: 1.5
  control_azimuth_steps: 120
  support_gap_m: 0.15
  min_obstacle_reflectivity: 0.02
  track_slip_factor: 3.0
drives:
  map:
    condition: clear
    spacing_m: 2.0
    phase: 0.0
    lateral_offset_m: 0.0
    speed_scale: 1.0
    direction: forward
    start_margin_m: 1.0
    seed: 0
    fog_mor_m: null
    rain_mmh: null
    lidar_dropout: 0.0
    lidar_range_sigma_m: 0.0
    camera_exposure: 1.0
    camera_blackout: false
  query:
    condition: clear
    spacing_m: 2.0
    phase: 0.5
    lateral_offset_m: 1.0
    speed_scale: 0.9
    direction: alternate
    start_margin_m: 1.5
    seed: 1
    fog_mor_m: null
    rain_mmh: null
    lidar_dropout: 0.0
    lidar_range_sigma_m: 0.0
    camera_exposure: 1.0
    camera_blackout: false
sim:
  timestep_s: 0.008333333333333333
  solver_iterations: 10
  workers: 2
  max_time_per_street_s: 400.0
odometry:
  slip_factor: 3.0
  wheel_noise_sigma: 0.02
  wheel_scale_sigma: 0.01
images:
  axes: heading
  extent_m: 20.0
  height_max_m: 8.0
  density_max: 8
  ground_band_m: 0.25
  ground_clearance_m: 0.05
  noise_filter: true
  noise_min_radius_m: 0.5
  noise_spacing_factor: 6.0
  noise_min_close: 2
  noise_residual_factor: 3.0
  fusion_mode: replace
  fusion_weight: 1.0
  depth_stride: 2
  depth_sampling: lidar_beams
  beam_tolerance_deg: 0.3
  thinned_mor_m: 40.0
  fov_yaw_offsets_deg:
  - -5.0
  - -2.5
  - 2.5
  - 5.0
  dror: false
  dror_radius_multiplier: 3.0
  dror_min_neighbours: 3
  dror_min_radius_m: 0.04
  workers: 2
train:
  epochs: 4
  batch_size: 128
  learning_rate: 0.0003
  momentum: 0.9
  labels: street
  place_m: 10.0
  seed: 0
  threads: 2
  split_train_fraction: 0.7
  split_seed: 0
  micro_batch: 8
  stream_images: true
retrieval:
  dim: 256
  epochs: 3
  batch_size: 96
  optimizer: adam
  learning_rate: 0.001
  momentum: 0.9
  schedule: cosine
  margin: 0.3
  positive_m: 5.0
  negative_m: 7.0
  shift_px: 6
  hard_negatives: true
  mining: hardest
  seed: 0
localize:
  feature_layer: pool2
  k: 1
  candidates: 10
  rotate_database: true
  thinned_views: true
  pca_dims: 128
  batch_size: 16
  index: brute
  hnsw_m: 32
  hnsw_ef_construction: 80
  hnsw_ef_search: 64
  low_memory: true
  track_neighbours: 1
  icp_threads: 2
track:
  motion_sigma_m: 0.25
  motion_sigma_per_m: 0.1
  kidnap_probability: 0.005
  temperature: 0.8
  estimate: mean
  mean_window_m: 2.0
  icp_hold_m: 10.0
  icp_follow_step_m: 0.5
  icp_relocalize_m: 5.0
  icp_threads: 2
robustness:
  variants:
  - rain
  - fog
  - dusk
  - night
  - fog_mor50
  - fog_mor30
  - fog_mor20
  - rain_5mmh
  - rain_25mmh
  - rain_50mmh
  - dropout_10
  - dropout_25
  - dropout_50
  - noise_2cm
  - noise_5cm
  - noise_10cm
  - exposure_x0.25
  - exposure_x0.5
  - exposure_x2
  - blackout
executor:
  backend: processes
  address: null
  workers: 2
