# streetloc pipeline parameters. Every stage validates the whole file at start
# (streetloc/config/params.py holds the schema, the allowed ranges and the defaults).

data:                         # where the drives come from (docs/recorded_drives.md)
  source: simulate            # simulate: the pybullet city | kitti: a recorded KITTI odometry dataset (LiDAR modes)
  kitti:                      # data.source kitti only
    root: data/kitti          # holds sequences/<NN>/ (velodyne/, poses.txt or ../../poses/<NN>.txt, calib.txt, times.txt)
    map: "00"
    query: "00"               # = map: one sequence, its first map_frames frames the map, its later revisits the queries
    map_frames: 0             # 0: the first half
    revisit_gap_s: 30.0       # queries at least this long after the map's last frame ...
    revisit_m: 5.0            # ... with a map frame this close (the queries that have a right answer)
    map_spacing_m: 1.0        # one map frame per this many metres driven (0: every frame)
    odometry: kiss-icp        # the queries' LiDAR odometry for the track stage | none (no tracking odometry: not tracked)
    voxel_size_m: 1.0
    beams: 64                 # the LiDAR (default: KITTI's Velodyne HDL-64E), its beams spread over elevation_deg
    elevation_deg: [-24.9, 2.0]
    azimuth_steps: 2083
    min_range_m: 2.5
    max_range_m: 120.0
    mount_height_m: 1.73      # above the ground

world:                        # the procedural city (paper II-I)
  seed: 0                     # another seed: another city with the same structure
  streets: 4                  # streets in the grid
  streets_x: 0                # of which along x (0: half, rounded up), the rest along y
  size_m: 100.0               # side of the square city (100 m x 100 m = 10,000 m²)
  road_width_m: 9.0
  sidewalk_width_m: 3.0
  curb_height_m: 0.15
  building_height_m: [6.0, 30.0]
  buildings_per_100m: 9.0     # along each street-facing block edge
  trees_per_100m: 7.0
  furniture_per_100m: 8.0     # lamps, benches, bins
  parked_cars_per_100m: 4.0   # per curb
  roadway_obstacles_per_100m: 6.0
  roadway_obstacle_lateral_m: [-1.0, 2.1]   # street frame, left of the centreline positive
  texture_px: 128             # facade texture resolution

robot:                        # 4-wheel skid-steer (paper II-G)
  body_length_m: 0.8
  body_width_m: 0.5
  body_height_m: 0.2
  body_mass_kg: 20.0
  wheel_radius_m: 0.15
  wheel_width_m: 0.1
  wheel_mass_kg: 1.5
  wheel_friction: 1.0
  motor_force_nm: 60.0

lidar:                        # 360° multi-beam, VLP-16-like
  beams: 16
  elevation_deg: [-15.0, 15.0]
  azimuth_steps: 360
  min_range_m: 0.1
  max_range_m: 30.0
  rate_hz: 10.0               # also the controller's rate
  mount_height_m: 0.3         # above the body's top
  num_threads: 1              # rayTestBatch threads per worker process
  min_reflectivity: 0.05      # detection threshold: a 5 % target at normal incidence at max_range_m
  intensity_saturation_m: 5.0 # 8-bit intensity 255: a white target at this range (streetloc/sensor_models/intensity.py)

camera:                       # Kinect-like RGB-D at the front
  width_px: 224
  height_px: 224
  hfov_deg: 57.0
  near_m: 0.05
  far_m: 80.0
  depth_min_m: 0.4
  depth_max_m: 40.0
  mount_height_m: 0.15        # above the body's top
  shadows: true

controller:                   # Braitenberg 3b + street-line following (paper II-H)
  cruise_speed_mps: 1.5
  threshold_m: 1.0            # returns farther than this are ignored (paper: 1 m)
  avoid_gain: 40.0
  fade_gain: 50.0              # line following fades out as the avoidance stimulus grows
  brake_gain: 0.6
  line_gain_lateral: 0.8
  line_gain_heading: 2.0
  max_turn_rate_rps: 1.5
  control_azimuth_steps: 120
  support_gap_m: 0.15         # a return counts when a neighbouring ray confirms it (rain drops do not)
  min_obstacle_reflectivity: 0.02  # and when its range-compensated intensity is a surface's (drop echoes are far weaker)
  track_slip_factor: 3.0

drives:                       # the recorded drives (paper II-J)
  map:
    condition: clear          # clear | rain | fog | dusk | night
    spacing_m: 0.5            # a frame every spacing_m metres along the street
    phase: 0.0                # stations at (k + phase) * spacing_m
    lateral_offset_m: 0.0     # the drive's line, left of the centreline positive
    speed_scale: 1.0
    direction: forward        # forward | reverse | alternate (even streets reversed)
    start_margin_m: 1.0
    seed: 0                   # sensor-noise seed
    fog_mor_m: null           # fog's meteorological optical range, m (null: the condition's, fog 100 m)
    rain_mmh: null            # rain rate, mm/h (null: the condition's, rain 10 mm/h)
    lidar_dropout: 0.0        # sensor faults on top of the condition (robustness sweeps)
    lidar_range_sigma_m: 0.0
    camera_exposure: 1.0
    camera_blackout: false
  query:
    condition: clear
    spacing_m: 0.5
    phase: 0.5                # half a spacing between the map's frames
    lateral_offset_m: 1.0     # 1 m beside the map drive's line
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

odometry:                     # wheel encoders, dead-reckoned (streetloc/sim/odometry.py)
  slip_factor: 3.0            # skid-steer effective-track factor of the odometry model
  wheel_noise_sigma: 0.02     # relative noise per wheel and physics step
  wheel_scale_sigma: 0.01     # relative scale error per wheel side and drive (tyre radius)

sim:
  timestep_s: 0.008333333333333333   # 1/120 s
  solver_iterations: 10
  workers: 2                  # processes, one pybullet client each
  max_time_per_street_s: 400.0

images:                       # PCA 2.5D images, IHS fusion, depth-to-2.5D (paper II-A, II-B)
  axes: heading               # heading: levelled, robot-aligned | pca: the paper's principal axes
  extent_m: 20.0              # image covers ±extent_m around the sensor (0.18 m pixels at 224 px)
  height_max_m: 8.0           # channel 0: highest point, 0..height_max_m
  density_max: 8              # channel 1: points per pixel, saturating
  ground_band_m: 0.25         # ground plane fitted by PCA on points this close to it
  ground_clearance_m: 0.05    # points at or below this height are removed
  noise_filter: true          # the PCA noise filter (paper ref. [13])
  noise_min_radius_m: 0.5
  noise_spacing_factor: 6.0
  noise_min_close: 2
  noise_residual_factor: 3.0
  fusion_mode: replace        # replace | blend the IHS intensity with depth
  fusion_weight: 1.0          # blend weight of depth (blend mode)
  depth_stride: 2             # depth pixels kept for depth-to-2.5D
  depth_sampling: lidar_beams # depth25d: the depth image at the LiDAR's beams (lidar_beams) or all of it (dense)
  beam_tolerance_deg: 0.3     # a depth pixel's largest angle from a LiDAR beam
  thinned_mor_m: 40.0         # fog-thinned LiDAR views: the scans in fog of this MOR (m); 0: none
  fov_yaw_offsets_deg: [-5.0, -2.5, 2.5, 5.0]  # map camera-view wedges also cut turned by these yaws (deg, left +)
  dror: false                 # DROR de-noising of every LiDAR scan before its image (Charron et al., 2018; docs/images.md)
  dror_radius_multiplier: 3.0 # search radius: max(dror_min_radius_m, multiplier · range · azimuth step)
  dror_min_neighbours: 3
  dror_min_radius_m: 0.04
  workers: 2

train:                        # the Table I CNN (paper II-K)
  epochs: 4
  batch_size: 128             # MATLAB's default mini-batch
  learning_rate: 0.0003
  momentum: 0.9
  labels: street              # street (the paper) | place (segments of place_m along each street)
  place_m: 10.0
  seed: 0
  threads: 2                  # fixed torch thread count (determinism)
  split_train_fraction: 0.7   # the random70 protocol: the paper's 70/30 split of the map drive
  split_seed: 0
  micro_batch: 0              # > 0: training steps this many images at a time (memory; docs/scale_and_memory.md)
  stream_images: false        # true: training images read per mini-batch from a scratch file

retrieval:                    # place descriptor trained for retrieval on the map drive (streetloc/cnn/retrieval.py)
  dim: 256                    # descriptor length (Table I's trunk, its fc layer the embedding)
  epochs: 3
  batch_size: 96              # anchors, their positives and their hard negatives, a third each
  optimizer: adam             # adam | sgd (with momentum)
  learning_rate: 0.001
  momentum: 0.9               # sgd only
  schedule: cosine            # constant | cosine (the learning rate decayed to 0 along the steps)
  margin: 0.3                 # triplet margin (unit-length descriptors)
  positive_m: 5.0             # positives: views within this of the anchor, facing the same way
  negative_m: 7.0             # negatives: views beyond this (BEVPlace++'s 5 / 7 m)
  shift_px: 6                 # views shifted sideways by up to this many pixels (about 1 m)
  hard_negatives: true        # each anchor's nearest far view in the last epoch's descriptor joins the batch
  mining: hardest             # hardest: batch-hard triplets | all: every triplet by metres in the batch
  seed: 0

localize:                     # CNN features + K-NN (paper II-D)
  feature_layer: pool2        # pool2 (6272-d) | fc
  k: 1                        # the K-NN vote's K (eq. 8; the vote stages alone read it)
  candidates: 10              # nearest views the search keeps per query: any k up to it re-searches nothing
  rotate_database: true       # database also holds each map view turned round (streets driven both ways)
  thinned_views: true         # lidar database also holds the fog-thinned map views
  pca_dims: 128               # features projected on their leading principal components (0: off)
  batch_size: 16              # CNN inference batch (small batches stay in cache)
  index: brute                # brute (exact) | kdtree | hnsw (Faiss graph, for big maps)
  hnsw_m: 32
  hnsw_ef_construction: 80
  hnsw_ef_search: 64
  low_memory: false           # true: freed memory back to the system at once (peak RSS; docs/scale_and_memory.md)
  track_neighbours: 1         # nearest views kept per query for the track stage (1: measured best, docs/tracking.md)
  icp_threads: 2              # threads registering the ICP modes' queries at once (same tables whatever it is)

track:                        # Bayes filter over the map's views along each drive (streetloc/tracking/bayes_filter.py)
  motion_sigma_m: 0.25        # along-street spread per update
  motion_sigma_per_m: 0.1     # plus this per metre of odometry
  kidnap_probability: 0.005   # mass spread uniformly over all views per update (recovery)
  temperature: 0.8            # likelihood exp(-z / temperature), z the frame's normalised distance
  estimate: mean              # mean (posterior mean near the mode) | mode
  mean_window_m: 2.0
  icp_hold_m: 10.0            # ICP modes: a frame without a kept registration carries the last one on by odometry this far
  icp_follow_step_m: 0.5      # ICP modes: register from the odometry's prediction; kept when it moves it at most this (0: off)
  icp_relocalize_m: 5.0       # ... until it has disagreed with the filter's estimate this many metres: re-localize
  icp_threads: 2              # threads tracking the ICP modes' street drives at once (same tables whatever it is)

robustness:                   # query-drive variants against the clear map (dvc.yaml: record_variant, localize_variant)
  variants: [rain, fog, dusk, night, fog_mor50, fog_mor30, fog_mor20, rain_5mmh, rain_25mmh, rain_50mmh,
             dropout_10, dropout_25, dropout_50, noise_2cm, noise_5cm, noise_10cm,
             exposure_x0.25, exposure_x0.5, exposure_x2, blackout]

executor:                     # where independent tasks run (streetloc/core/executor.py); outputs are the same
  backend: processes          # processes (local, each stage's workers param) | dask (a Dask cluster)
  address: null               # dask: null starts a local cluster of `workers`; else tcp://host:8786
  workers: 2                  # processes of the local Dask cluster (address null)
