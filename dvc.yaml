stages:
  simulate:
    cmd: python stages/simulate.py
    deps:
    - ${data.kitti.root}
    - stages/simulate.py
    - streetloc/__init__.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/executor.py
    - streetloc/core/figures.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/core/protocols.py
    - streetloc/datasets/__init__.py
    - streetloc/datasets/import_kitti.py
    - streetloc/datasets/kitti.py
    - streetloc/datasets/kitti_source.py
    - streetloc/datasets/lidar_odometry.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exactmath.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/simulate.py
    - streetloc/sensor_models/__init__.py
    - streetloc/sensor_models/beams.py
    - streetloc/sensor_models/camera_condition.py
    - streetloc/sensor_models/faults.py
    - streetloc/sensor_models/intensity.py
    - streetloc/sensor_models/lidar_condition.py
    - streetloc/sensor_models/weather.py
    - streetloc/sim/__init__.py
    - streetloc/sim/controller.py
    - streetloc/sim/drive.py
    - streetloc/sim/figures.py
    - streetloc/sim/odometry.py
    - streetloc/sim/recording.py
    - streetloc/sim/robot.py
    - streetloc/sim/sensors.py
    - streetloc/sim/world.py
    params:
    - data
    - world
    - robot
    - lidar
    - camera
    - controller
    - drives
    - sim
    - odometry
    - executor
    outs:
    - data/raw
    - reports/simulate:
        cache: false
    metrics:
    - reports/simulate_metrics.json:
        cache: false
  images:
    cmd: python stages/images.py
    deps:
    - stages/images.py
    - data/raw
    - streetloc/__init__.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/executor.py
    - streetloc/core/figures.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exactmath.py
    - streetloc/imaging/__init__.py
    - streetloc/imaging/depth25d.py
    - streetloc/imaging/dror.py
    - streetloc/imaging/figures.py
    - streetloc/imaging/frames.py
    - streetloc/imaging/ihs.py
    - streetloc/imaging/kinds.py
    - streetloc/imaging/pca25d.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/images.py
    - streetloc/sensor_models/__init__.py
    - streetloc/sensor_models/beams.py
    - streetloc/sensor_models/weather.py
    params:
    - data.source
    - images
    - executor
    outs:
    - data/images
    - reports/images:
        cache: false
  train:
    cmd: python stages/train.py
    deps:
    - stages/train.py
    - data/images
    - streetloc/__init__.py
    - streetloc/cnn/__init__.py
    - streetloc/cnn/microbatch.py
    - streetloc/cnn/network.py
    - streetloc/cnn/training.py
    - streetloc/cnn/training_images.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/executor.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/core/protocols.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exacttorch.py
    - streetloc/imaging/__init__.py
    - streetloc/imaging/image_files.py
    - streetloc/imaging/kinds.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/train.py
    params:
    - data.source
    - train
    - executor
    outs:
    - models/table1
    - reports/train:
        cache: false
  train_retrieval:
    cmd: python stages/train_retrieval.py
    deps:
    - stages/train_retrieval.py
    - data/images
    - streetloc/__init__.py
    - streetloc/cnn/__init__.py
    - streetloc/cnn/microbatch.py
    - streetloc/cnn/network.py
    - streetloc/cnn/retrieval.py
    - streetloc/cnn/training.py
    - streetloc/cnn/training_images.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/core/protocols.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exactmath.py
    - streetloc/exact/exacttorch.py
    - streetloc/imaging/__init__.py
    - streetloc/imaging/image_files.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/train_retrieval.py
    params:
    - retrieval
    - train.threads
    - train.split_train_fraction
    - train.split_seed
    outs:
    - models/retrieval
    - reports/train_retrieval:
        cache: false
  localize:
    cmd: python stages/localize.py
    deps:
    - stages/localize.py
    - data/raw
    - data/images
    - models/table1
    - models/retrieval
    - streetloc/__init__.py
    - streetloc/cnn/__init__.py
    - streetloc/cnn/microbatch.py
    - streetloc/cnn/network.py
    - streetloc/cnn/retrieval.py
    - streetloc/cnn/training.py
    - streetloc/cnn/training_images.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/core/protocols.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exactmath.py
    - streetloc/exact/exacttorch.py
    - streetloc/icp/__init__.py
    - streetloc/icp/query_icp.py
    - streetloc/icp/registration.py
    - streetloc/imaging/__init__.py
    - streetloc/imaging/depth25d.py
    - streetloc/imaging/dror.py
    - streetloc/imaging/image_files.py
    - streetloc/imaging/kinds.py
    - streetloc/imaging/pca25d.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/localize.py
    - streetloc/place/__init__.py
    - streetloc/place/knn.py
    - streetloc/place/localizer.py
    - streetloc/place/matches.py
    - streetloc/place/modes.py
    - streetloc/place/rerank.py
    - streetloc/place/result_tables.py
    - streetloc/place/scancontext.py
    - streetloc/sensor_models/__init__.py
    - streetloc/sensor_models/beams.py
    params:
    - data.source
    - localize.feature_layer
    - localize.candidates
    - localize.rotate_database
    - localize.thinned_views
    - localize.pca_dims
    - localize.batch_size
    - localize.index
    - localize.hnsw_m
    - localize.hnsw_ef_construction
    - localize.hnsw_ef_search
    - localize.low_memory
    - localize.track_neighbours
    - localize.icp_threads
    - train.seed
    - train.threads
    - train.split_train_fraction
    - train.split_seed
    outs:
    - data/features
    - data/neighbours
    - data/matches
  vote:
    cmd: python stages/vote.py
    deps:
    - stages/vote.py
    - data/matches
    - streetloc/__init__.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/core/protocols.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exactmath.py
    - streetloc/icp/__init__.py
    - streetloc/icp/query_icp.py
    - streetloc/icp/registration.py
    - streetloc/imaging/__init__.py
    - streetloc/imaging/depth25d.py
    - streetloc/imaging/dror.py
    - streetloc/imaging/kinds.py
    - streetloc/imaging/pca25d.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/vote.py
    - streetloc/place/__init__.py
    - streetloc/place/matches.py
    - streetloc/place/modes.py
    - streetloc/place/result_tables.py
    - streetloc/sensor_models/__init__.py
    - streetloc/sensor_models/beams.py
    params:
    - localize.k
    outs:
    - reports/queries:
        cache: false
  track:
    cmd: python stages/track.py
    deps:
    - stages/track.py
    - data/raw
    - data/images
    - reports/queries
    - data/neighbours
    - data/features/drives_icp_targets.npz
    - streetloc/__init__.py
    - streetloc/cnn/__init__.py
    - streetloc/cnn/microbatch.py
    - streetloc/cnn/network.py
    - streetloc/cnn/retrieval.py
    - streetloc/cnn/training.py
    - streetloc/cnn/training_images.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/core/protocols.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exactmath.py
    - streetloc/exact/exacttorch.py
    - streetloc/icp/__init__.py
    - streetloc/icp/query_icp.py
    - streetloc/icp/registration.py
    - streetloc/imaging/__init__.py
    - streetloc/imaging/depth25d.py
    - streetloc/imaging/dror.py
    - streetloc/imaging/image_files.py
    - streetloc/imaging/kinds.py
    - streetloc/imaging/pca25d.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/track.py
    - streetloc/place/__init__.py
    - streetloc/place/knn.py
    - streetloc/place/localizer.py
    - streetloc/place/matches.py
    - streetloc/place/modes.py
    - streetloc/place/rerank.py
    - streetloc/place/result_tables.py
    - streetloc/place/scancontext.py
    - streetloc/sensor_models/__init__.py
    - streetloc/sensor_models/beams.py
    - streetloc/sim/__init__.py
    - streetloc/sim/odometry.py
    - streetloc/tracking/__init__.py
    - streetloc/tracking/bayes_filter.py
    - streetloc/tracking/drive_tracking.py
    - streetloc/tracking/icp_follow.py
    params:
    - data.source
    - track
    outs:
    - reports/tracked:
        cache: false
    - reports/trajectories:
        cache: false
  evaluate:
    cmd: python stages/evaluate.py
    deps:
    - stages/evaluate.py
    - reports/queries
    - reports/tracked
    - streetloc/__init__.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/figures.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/core/protocols.py
    - streetloc/evaluation/__init__.py
    - streetloc/evaluation/metrics.py
    - streetloc/evaluation/plots.py
    - streetloc/evaluation/tables.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exactmath.py
    - streetloc/imaging/__init__.py
    - streetloc/imaging/kinds.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/evaluate.py
    - streetloc/place/__init__.py
    - streetloc/place/modes.py
    - streetloc/sensor_models/__init__.py
    - streetloc/sensor_models/intensity.py
    - streetloc/sim/__init__.py
    - streetloc/sim/figures.py
    - streetloc/sim/odometry.py
    - streetloc/sim/world.py
    - streetloc/tracking/__init__.py
    - streetloc/tracking/bayes_filter.py
    params:
    - data.kitti.odometry
    - data.source
    - world
    outs:
    - reports/evaluate:
        cache: false
    - reports/per_street.csv:
        cache: false
    - reports/metrics.json:
        cache: false
    metrics:
    - reports/headline.json:
        cache: false
  record_variant:
    foreach: ${robustness.variants}
    do:
      cmd: python stages/record_variant.py ${item}
      deps:
      - stages/record_variant.py
      - data/raw/query
      - streetloc/__init__.py
      - streetloc/config/__init__.py
      - streetloc/config/conditions.py
      - streetloc/config/params.py
      - streetloc/config/variants.py
      - streetloc/core/__init__.py
      - streetloc/core/entry.py
      - streetloc/core/executor.py
      - streetloc/core/io.py
      - streetloc/core/logs.py
      - streetloc/core/stage_times.py
      - streetloc/core/variant_files.py
      - streetloc/exact/__init__.py
      - streetloc/exact/exactmath.py
      - streetloc/imaging/__init__.py
      - streetloc/imaging/depth25d.py
      - streetloc/imaging/dror.py
      - streetloc/imaging/frames.py
      - streetloc/imaging/ihs.py
      - streetloc/imaging/kinds.py
      - streetloc/imaging/pca25d.py
      - streetloc/pipeline/__init__.py
      - streetloc/pipeline/record_variant.py
      - streetloc/place/__init__.py
      - streetloc/place/modes.py
      - streetloc/sensor_models/__init__.py
      - streetloc/sensor_models/beams.py
      - streetloc/sensor_models/camera_condition.py
      - streetloc/sensor_models/faults.py
      - streetloc/sensor_models/intensity.py
      - streetloc/sensor_models/lidar_condition.py
      - streetloc/sensor_models/weather.py
      - streetloc/sim/__init__.py
      - streetloc/sim/controller.py
      - streetloc/sim/drive.py
      - streetloc/sim/odometry.py
      - streetloc/sim/recording.py
      - streetloc/sim/robot.py
      - streetloc/sim/sensors.py
      - streetloc/sim/world.py
      params:
      - world
      - robot
      - lidar
      - camera
      - controller
      - drives.query
      - sim
      - odometry
      - images
      - executor
      outs:
      - data/robustness/${item}
      # Committed (cache: false), which also keeps DVC from restoring a killed run from its run
      # cache instead of running it again (the run clears the partial temporary left beside).
      - reports/robustness_modes/${item}.json:
          cache: false
  localize_variant:
    foreach: ${robustness.variants}
    do:
      cmd: python stages/localize_variant.py ${item}
      deps:
      - stages/localize_variant.py
      - data/robustness/${item}
      - reports/robustness_modes/${item}.json
      - data/raw/map/sensors.json
      - data/images/map/index.csv
      - data/features
      - models/table1
      - models/retrieval
      - streetloc/__init__.py
      - streetloc/cnn/__init__.py
      - streetloc/cnn/microbatch.py
      - streetloc/cnn/network.py
      - streetloc/cnn/retrieval.py
      - streetloc/cnn/training.py
      - streetloc/cnn/training_images.py
      - streetloc/config/__init__.py
      - streetloc/config/conditions.py
      - streetloc/config/params.py
      - streetloc/config/variants.py
      - streetloc/core/__init__.py
      - streetloc/core/entry.py
      - streetloc/core/io.py
      - streetloc/core/logs.py
      - streetloc/core/protocols.py
      - streetloc/core/stage_times.py
      - streetloc/core/variant_files.py
      - streetloc/exact/__init__.py
      - streetloc/exact/exactmath.py
      - streetloc/exact/exacttorch.py
      - streetloc/icp/__init__.py
      - streetloc/icp/query_icp.py
      - streetloc/icp/registration.py
      - streetloc/imaging/__init__.py
      - streetloc/imaging/depth25d.py
      - streetloc/imaging/dror.py
      - streetloc/imaging/image_files.py
      - streetloc/imaging/kinds.py
      - streetloc/imaging/pca25d.py
      - streetloc/pipeline/__init__.py
      - streetloc/pipeline/localize_variant.py
      - streetloc/place/__init__.py
      - streetloc/place/knn.py
      - streetloc/place/localizer.py
      - streetloc/place/matches.py
      - streetloc/place/modes.py
      - streetloc/place/rerank.py
      - streetloc/place/result_tables.py
      - streetloc/place/scancontext.py
      - streetloc/sensor_models/__init__.py
      - streetloc/sensor_models/beams.py
      params:
      - localize.feature_layer
      - localize.candidates
      - localize.rotate_database
      - localize.thinned_views
      - localize.pca_dims
      - localize.batch_size
      - localize.index
      - localize.hnsw_m
      - localize.hnsw_ef_construction
      - localize.hnsw_ef_search
      - localize.low_memory
      - localize.track_neighbours
      - localize.icp_threads
      - train.seed
      - train.threads
      outs:
      - data/robustness_neighbours/${item}
      - data/robustness_matches/${item}
  track_variant:
    foreach: ${robustness.variants}
    do:
      cmd: python stages/track_variant.py ${item}
      deps:
      - stages/track_variant.py
      - data/robustness/${item}
      - reports/robustness_modes/${item}.json
      - data/robustness_neighbours/${item}
      - data/raw/map/sensors.json
      - data/raw/query/poses.csv
      - data/images/map/index.csv
      - data/features/drives_icp_targets.npz
      - reports/tracked
      - streetloc/__init__.py
      - streetloc/config/__init__.py
      - streetloc/config/conditions.py
      - streetloc/config/params.py
      - streetloc/config/variants.py
      - streetloc/core/__init__.py
      - streetloc/core/entry.py
      - streetloc/core/io.py
      - streetloc/core/logs.py
      - streetloc/core/protocols.py
      - streetloc/core/stage_times.py
      - streetloc/core/variant_files.py
      - streetloc/evaluation/__init__.py
      - streetloc/evaluation/metrics.py
      - streetloc/evaluation/tables.py
      - streetloc/exact/__init__.py
      - streetloc/exact/exactmath.py
      - streetloc/icp/__init__.py
      - streetloc/icp/query_icp.py
      - streetloc/icp/registration.py
      - streetloc/imaging/__init__.py
      - streetloc/imaging/depth25d.py
      - streetloc/imaging/dror.py
      - streetloc/imaging/image_files.py
      - streetloc/imaging/kinds.py
      - streetloc/imaging/pca25d.py
      - streetloc/pipeline/__init__.py
      - streetloc/pipeline/track_variant.py
      - streetloc/place/__init__.py
      - streetloc/place/modes.py
      - streetloc/place/result_tables.py
      - streetloc/sensor_models/__init__.py
      - streetloc/sensor_models/beams.py
      - streetloc/sensor_models/intensity.py
      - streetloc/sim/__init__.py
      - streetloc/sim/odometry.py
      - streetloc/sim/world.py
      - streetloc/tracking/__init__.py
      - streetloc/tracking/bayes_filter.py
      - streetloc/tracking/drive_tracking.py
      - streetloc/tracking/icp_follow.py
      params:
      - track
      outs:
      - reports/robustness_tracked/${item}.json:
          cache: false
  robustness_summary:
    cmd: python stages/robustness_summary.py
    deps:
    - stages/robustness_summary.py
    - reports/metrics.json
    - reports/queries
    - data/robustness_matches
    - reports/robustness_modes
    - reports/robustness_tracked
    - streetloc/__init__.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/figures.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/core/protocols.py
    - streetloc/core/variant_files.py
    - streetloc/evaluation/__init__.py
    - streetloc/evaluation/metrics.py
    - streetloc/evaluation/plots.py
    - streetloc/evaluation/tables.py
    - streetloc/exact/__init__.py
    - streetloc/exact/exactmath.py
    - streetloc/icp/__init__.py
    - streetloc/icp/query_icp.py
    - streetloc/icp/registration.py
    - streetloc/imaging/__init__.py
    - streetloc/imaging/depth25d.py
    - streetloc/imaging/dror.py
    - streetloc/imaging/kinds.py
    - streetloc/imaging/pca25d.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/robustness_summary.py
    - streetloc/place/__init__.py
    - streetloc/place/matches.py
    - streetloc/place/modes.py
    - streetloc/place/result_tables.py
    - streetloc/sensor_models/__init__.py
    - streetloc/sensor_models/beams.py
    - streetloc/sensor_models/intensity.py
    - streetloc/sim/__init__.py
    - streetloc/sim/figures.py
    - streetloc/sim/odometry.py
    - streetloc/sim/world.py
    - streetloc/tracking/__init__.py
    - streetloc/tracking/bayes_filter.py
    params:
    - localize.k
    - robustness.variants
    outs:
    - reports/robustness:
        cache: false
    - reports/robustness_plots:
        cache: false
    - reports/robustness.json:
        cache: false
    metrics:
    - reports/robustness_headline.json:
        cache: false
  report:
    cmd: python stages/report.py
    deps:
    - stages/report.py
    - reports/metrics.json
    - reports/per_street.csv
    - reports/robustness.json
    - reports/benchmarks/knn_scaling.csv
    - streetloc/__init__.py
    - streetloc/config/__init__.py
    - streetloc/config/conditions.py
    - streetloc/config/params.py
    - streetloc/config/variants.py
    - streetloc/core/__init__.py
    - streetloc/core/entry.py
    - streetloc/core/io.py
    - streetloc/core/logs.py
    - streetloc/pipeline/__init__.py
    - streetloc/pipeline/report.py
    params:
    - data
    - world
    - robot
    - lidar
    - camera
    - controller
    - drives
    - sim
    - odometry
    - images
    - train
    - localize
    - track
    - robustness
    - executor
    outs:
    - reports/report.md:
        cache: false
plots:
- reports/simulate/city_map.png
- reports/simulate/conditions.png
- reports/images/fig8_panel.png
- reports/evaluate/confusion.png
- reports/evaluate/error_cdf.png
- reports/evaluate/trajectories.png
- reports/robustness_plots/robustness.png
- robustness_accuracy:
    template: linear
    x: variant
    y:
      reports/robustness_plots/lidar.csv: street_accuracy
      reports/robustness_plots/lidar_icp.csv: street_accuracy
      reports/robustness_plots/scancontext.csv: street_accuracy
      reports/robustness_plots/pixels.csv: street_accuracy
      reports/robustness_plots/rgbd.csv: street_accuracy
      reports/robustness_plots/depth25d.csv: street_accuracy
      reports/robustness_plots/paper.csv: street_accuracy
      reports/robustness_plots/depth25d@tracked.csv: street_accuracy
      reports/robustness_plots/depth25d_icp@tracked.csv: street_accuracy
      reports/robustness_plots/lidar_icp@tracked.csv: street_accuracy
- robustness_error:
    template: linear
    x: variant
    y:
      reports/robustness_plots/lidar.csv: med_m
      reports/robustness_plots/lidar_icp.csv: med_m
      reports/robustness_plots/scancontext.csv: med_m
      reports/robustness_plots/pixels.csv: med_m
      reports/robustness_plots/rgbd.csv: med_m
      reports/robustness_plots/depth25d.csv: med_m
      reports/robustness_plots/paper.csv: med_m
      reports/robustness_plots/depth25d@tracked.csv: med_m
      reports/robustness_plots/depth25d_icp@tracked.csv: med_m
      reports/robustness_plots/lidar_icp@tracked.csv: med_m
- training_curve:
    template: linear
    x: iteration
    y:
      reports/train/drives_lidar25d.csv: loss
      reports/train/drives_fusion.csv: loss
      reports/train/drives_lidar25d_fov.csv: loss
- error_cdf:
    template: linear
    x: error_m
    y:
      reports/evaluate/cdf/paper.csv: fraction
      reports/evaluate/cdf/lidar.csv: fraction
      reports/evaluate/cdf/rgbd.csv: fraction
      reports/evaluate/cdf/depth25d.csv: fraction
      reports/evaluate/cdf/oracle.csv: fraction
      reports/evaluate/cdf/pixels.csv: fraction
      reports/evaluate/cdf/scancontext.csv: fraction
      reports/evaluate/cdf/lidar_icp.csv: fraction
      reports/evaluate/cdf/tracked_depth25d.csv: fraction
      reports/evaluate/cdf/tracked_depth25d_icp.csv: fraction
      reports/evaluate/cdf/tracked_lidar_icp.csv: fraction
- confusion_lidar:
    template: confusion
    x: predicted
    y:
      reports/evaluate/confusion/lidar.csv: actual
- confusion_paper:
    template: confusion
    x: predicted
    y:
      reports/evaluate/confusion/paper.csv: actual
- confusion_rgbd:
    template: confusion
    x: predicted
    y:
      reports/evaluate/confusion/rgbd.csv: actual
- confusion_depth25d:
    template: confusion
    x: predicted
    y:
      reports/evaluate/confusion/depth25d.csv: actual
- reports/simulate/street_1.png
- reports/simulate/street_2.png
- reports/simulate/street_3.png
- reports/simulate/street_4.png
