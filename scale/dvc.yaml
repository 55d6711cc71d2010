# The city-size study (docs/scale_and_memory.md): written by scripts/write_scale_dvc.py from
# ../dvc.yaml and checked by tests/test_scale.py; edit those, not this file.
# Run it from the repository root: dvc repro scale/dvc.yaml
stages:
  configure:
    foreach: ${cities}
    do:
      cmd: python ../stages/scale_configure.py ${key}
      deps:
      - ${base}
      - ../stages/scale_configure.py
      - ../streetloc/__init__.py
      - ../streetloc/config/__init__.py
      - ../streetloc/config/conditions.py
      - ../streetloc/config/params.py
      - ../streetloc/config/variants.py
      - ../streetloc/core/__init__.py
      - ../streetloc/core/entry.py
      - ../streetloc/core/io.py
      - ../streetloc/core/logs.py
      - ../streetloc/scale/__init__.py
      - ../streetloc/scale/cities.py
      - ../streetloc/scale/config.py
      - ../streetloc/scale/entry.py
      params:
      - base
      - spacing_m
      - memory
      - cities.${key}
      outs:
      - cities/${key}/params.yaml:
          cache: false
  simulate:
    foreach: ${cities}
    do:
      wdir: cities/${key}
      cmd: python -m streetloc.scale.measure ../../measured/${key}/simulate.json -- python ../../../stages/simulate.py
      deps:
      - ../../../stages/simulate.py
      - ../../../streetloc/__init__.py
      - ../../../streetloc/config/__init__.py
      - ../../../streetloc/config/conditions.py
      - ../../../streetloc/config/params.py
      - ../../../streetloc/config/variants.py
      - ../../../streetloc/core/__init__.py
      - ../../../streetloc/core/entry.py
      - ../../../streetloc/core/executor.py
      - ../../../streetloc/core/figures.py
      - ../../../streetloc/core/io.py
      - ../../../streetloc/core/logs.py
      - ../../../streetloc/core/protocols.py
      - ../../../streetloc/datasets/__init__.py
      - ../../../streetloc/datasets/import_kitti.py
      - ../../../streetloc/datasets/kitti.py
      - ../../../streetloc/datasets/kitti_source.py
      - ../../../streetloc/datasets/lidar_odometry.py
      - ../../../streetloc/exact/__init__.py
      - ../../../streetloc/exact/exactmath.py
      - ../../../streetloc/pipeline/__init__.py
      - ../../../streetloc/pipeline/simulate.py
      - ../../../streetloc/sensor_models/__init__.py
      - ../../../streetloc/sensor_models/beams.py
      - ../../../streetloc/sensor_models/camera_condition.py
      - ../../../streetloc/sensor_models/faults.py
      - ../../../streetloc/sensor_models/intensity.py
      - ../../../streetloc/sensor_models/lidar_condition.py
      - ../../../streetloc/sensor_models/weather.py
      - ../../../streetloc/sim/__init__.py
      - ../../../streetloc/sim/controller.py
      - ../../../streetloc/sim/drive.py
      - ../../../streetloc/sim/figures.py
      - ../../../streetloc/sim/odometry.py
      - ../../../streetloc/sim/recording.py
      - ../../../streetloc/sim/robot.py
      - ../../../streetloc/sim/sensors.py
      - ../../../streetloc/sim/world.py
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
      - reports/simulate
      metrics:
      - reports/simulate_metrics.json:
          cache: false
  images:
    foreach: ${cities}
    do:
      wdir: cities/${key}
      cmd: python -m streetloc.scale.measure ../../measured/${key}/images.json -- python ../../../stages/images.py
      deps:
      - data/raw
      - ../../../stages/images.py
      - ../../../streetloc/__init__.py
      - ../../../streetloc/config/__init__.py
      - ../../../streetloc/config/conditions.py
      - ../../../streetloc/config/params.py
      - ../../../streetloc/config/variants.py
      - ../../../streetloc/core/__init__.py
      - ../../../streetloc/core/entry.py
      - ../../../streetloc/core/executor.py
      - ../../../streetloc/core/figures.py
      - ../../../streetloc/core/io.py
      - ../../../streetloc/core/logs.py
      - ../../../streetloc/exact/__init__.py
      - ../../../streetloc/exact/exactmath.py
      - ../../../streetloc/imaging/__init__.py
      - ../../../streetloc/imaging/depth25d.py
      - ../../../streetloc/imaging/dror.py
      - ../../../streetloc/imaging/figures.py
      - ../../../streetloc/imaging/frames.py
      - ../../../streetloc/imaging/ihs.py
      - ../../../streetloc/imaging/kinds.py
      - ../../../streetloc/imaging/pca25d.py
      - ../../../streetloc/pipeline/__init__.py
      - ../../../streetloc/pipeline/images.py
      - ../../../streetloc/sensor_models/__init__.py
      - ../../../streetloc/sensor_models/beams.py
      - ../../../streetloc/sensor_models/weather.py
      params:
      - data.source
      - images
      - executor
      outs:
      - data/images
      - reports/images
  train:
    foreach: ${cities}
    do:
      wdir: cities/${key}
      cmd: python -m streetloc.scale.measure ../../measured/${key}/train.json -- python ../../../stages/train.py
      deps:
      - data/images
      - ../../../stages/train.py
      - ../../../streetloc/__init__.py
      - ../../../streetloc/cnn/__init__.py
      - ../../../streetloc/cnn/microbatch.py
      - ../../../streetloc/cnn/network.py
      - ../../../streetloc/cnn/training.py
      - ../../../streetloc/cnn/training_images.py
      - ../../../streetloc/config/__init__.py
      - ../../../streetloc/config/conditions.py
      - ../../../streetloc/config/params.py
      - ../../../streetloc/config/variants.py
      - ../../../streetloc/core/__init__.py
      - ../../../streetloc/core/entry.py
      - ../../../streetloc/core/executor.py
      - ../../../streetloc/core/io.py
      - ../../../streetloc/core/logs.py
      - ../../../streetloc/core/protocols.py
      - ../../../streetloc/exact/__init__.py
      - ../../../streetloc/exact/exacttorch.py
      - ../../../streetloc/imaging/__init__.py
      - ../../../streetloc/imaging/image_files.py
      - ../../../streetloc/imaging/kinds.py
      - ../../../streetloc/pipeline/__init__.py
      - ../../../streetloc/pipeline/train.py
      params:
      - data.source
      - train
      - executor
      outs:
      - models/table1
      - reports/train
  train_retrieval:
    foreach: ${cities}
    do:
      wdir: cities/${key}
      cmd: python -m streetloc.scale.measure ../../measured/${key}/train_retrieval.json -- python ../../../stages/train_retrieval.py
      deps:
      - data/images
      - ../../../stages/train_retrieval.py
      - ../../../streetloc/__init__.py
      - ../../../streetloc/cnn/__init__.py
      - ../../../streetloc/cnn/microbatch.py
      - ../../../streetloc/cnn/network.py
      - ../../../streetloc/cnn/retrieval.py
      - ../../../streetloc/cnn/training.py
      - ../../../streetloc/cnn/training_images.py
      - ../../../streetloc/config/__init__.py
      - ../../../streetloc/config/conditions.py
      - ../../../streetloc/config/params.py
      - ../../../streetloc/config/variants.py
      - ../../../streetloc/core/__init__.py
      - ../../../streetloc/core/entry.py
      - ../../../streetloc/core/io.py
      - ../../../streetloc/core/logs.py
      - ../../../streetloc/core/protocols.py
      - ../../../streetloc/exact/__init__.py
      - ../../../streetloc/exact/exactmath.py
      - ../../../streetloc/exact/exacttorch.py
      - ../../../streetloc/imaging/__init__.py
      - ../../../streetloc/imaging/image_files.py
      - ../../../streetloc/pipeline/__init__.py
      - ../../../streetloc/pipeline/train_retrieval.py
      params:
      - retrieval
      - train.threads
      - train.split_train_fraction
      - train.split_seed
      outs:
      - models/retrieval
      - reports/train_retrieval
  localize:
    foreach: ${cities}
    do:
      wdir: cities/${key}
      cmd: python -m streetloc.scale.measure ../../measured/${key}/localize.json -- python ../../../stages/localize.py
      deps:
      - data/raw
      - data/images
      - models/table1
      - models/retrieval
      - ../../../stages/localize.py
      - ../../../streetloc/__init__.py
      - ../../../streetloc/cnn/__init__.py
      - ../../../streetloc/cnn/microbatch.py
      - ../../../streetloc/cnn/network.py
      - ../../../streetloc/cnn/retrieval.py
      - ../../../streetloc/cnn/training.py
      - ../../../streetloc/cnn/training_images.py
      - ../../../streetloc/config/__init__.py
      - ../../../streetloc/config/conditions.py
      - ../../../streetloc/config/params.py
      - ../../../streetloc/config/variants.py
      - ../../../streetloc/core/__init__.py
      - ../../../streetloc/core/entry.py
      - ../../../streetloc/core/io.py
      - ../../../streetloc/core/logs.py
      - ../../../streetloc/core/protocols.py
      - ../../../streetloc/exact/__init__.py
      - ../../../streetloc/exact/exactmath.py
      - ../../../streetloc/exact/exacttorch.py
      - ../../../streetloc/icp/__init__.py
      - ../../../streetloc/icp/query_icp.py
      - ../../../streetloc/icp/registration.py
      - ../../../streetloc/imaging/__init__.py
      - ../../../streetloc/imaging/depth25d.py
      - ../../../streetloc/imaging/dror.py
      - ../../../streetloc/imaging/image_files.py
      - ../../../streetloc/imaging/kinds.py
      - ../../../streetloc/imaging/pca25d.py
      - ../../../streetloc/pipeline/__init__.py
      - ../../../streetloc/pipeline/localize.py
      - ../../../streetloc/place/__init__.py
      - ../../../streetloc/place/knn.py
      - ../../../streetloc/place/localizer.py
      - ../../../streetloc/place/matches.py
      - ../../../streetloc/place/modes.py
      - ../../../streetloc/place/rerank.py
      - ../../../streetloc/place/result_tables.py
      - ../../../streetloc/place/scancontext.py
      - ../../../streetloc/sensor_models/__init__.py
      - ../../../streetloc/sensor_models/beams.py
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
    foreach: ${cities}
    do:
      wdir: cities/${key}
      cmd: python -m streetloc.scale.measure ../../measured/${key}/vote.json -- python ../../../stages/vote.py
      deps:
      - data/matches
      - ../../../stages/vote.py
      - ../../../streetloc/__init__.py
      - ../../../streetloc/config/__init__.py
      - ../../../streetloc/config/conditions.py
      - ../../../streetloc/config/params.py
      - ../../../streetloc/config/variants.py
      - ../../../streetloc/core/__init__.py
      - ../../../streetloc/core/entry.py
      - ../../../streetloc/core/io.py
      - ../../../streetloc/core/logs.py
      - ../../../streetloc/core/protocols.py
      - ../../../streetloc/exact/__init__.py
      - ../../../streetloc/exact/exactmath.py
      - ../../../streetloc/icp/__init__.py
      - ../../../streetloc/icp/query_icp.py
      - ../../../streetloc/icp/registration.py
      - ../../../streetloc/imaging/__init__.py
      - ../../../streetloc/imaging/depth25d.py
      - ../../../streetloc/imaging/dror.py
      - ../../../streetloc/imaging/kinds.py
      - ../../../streetloc/imaging/pca25d.py
      - ../../../streetloc/pipeline/__init__.py
      - ../../../streetloc/pipeline/vote.py
      - ../../../streetloc/place/__init__.py
      - ../../../streetloc/place/matches.py
      - ../../../streetloc/place/modes.py
      - ../../../streetloc/place/result_tables.py
      - ../../../streetloc/sensor_models/__init__.py
      - ../../../streetloc/sensor_models/beams.py
      params:
      - localize.k
      outs:
      - reports/queries
  track:
    foreach: ${cities}
    do:
      wdir: cities/${key}
      cmd: python -m streetloc.scale.measure ../../measured/${key}/track.json -- python ../../../stages/track.py
      deps:
      - data/raw
      - data/images
      - reports/queries
      - data/neighbours
      - data/features/drives_icp_targets.npz
      - ../../../stages/track.py
      - ../../../streetloc/__init__.py
      - ../../../streetloc/cnn/__init__.py
      - ../../../streetloc/cnn/microbatch.py
      - ../../../streetloc/cnn/network.py
      - ../../../streetloc/cnn/retrieval.py
      - ../../../streetloc/cnn/training.py
      - ../../../streetloc/cnn/training_images.py
      - ../../../streetloc/config/__init__.py
      - ../../../streetloc/config/conditions.py
      - ../../../streetloc/config/params.py
      - ../../../streetloc/config/variants.py
      - ../../../streetloc/core/__init__.py
      - ../../../streetloc/core/entry.py
      - ../../../streetloc/core/io.py
      - ../../../streetloc/core/logs.py
      - ../../../streetloc/core/protocols.py
      - ../../../streetloc/exact/__init__.py
      - ../../../streetloc/exact/exactmath.py
      - ../../../streetloc/exact/exacttorch.py
      - ../../../streetloc/icp/__init__.py
      - ../../../streetloc/icp/query_icp.py
      - ../../../streetloc/icp/registration.py
      - ../../../streetloc/imaging/__init__.py
      - ../../../streetloc/imaging/depth25d.py
      - ../../../streetloc/imaging/dror.py
      - ../../../streetloc/imaging/image_files.py
      - ../../../streetloc/imaging/kinds.py
      - ../../../streetloc/imaging/pca25d.py
      - ../../../streetloc/pipeline/__init__.py
      - ../../../streetloc/pipeline/track.py
      - ../../../streetloc/place/__init__.py
      - ../../../streetloc/place/knn.py
      - ../../../streetloc/place/localizer.py
      - ../../../streetloc/place/matches.py
      - ../../../streetloc/place/modes.py
      - ../../../streetloc/place/rerank.py
      - ../../../streetloc/place/result_tables.py
      - ../../../streetloc/place/scancontext.py
      - ../../../streetloc/sensor_models/__init__.py
      - ../../../streetloc/sensor_models/beams.py
      - ../../../streetloc/sim/__init__.py
      - ../../../streetloc/sim/odometry.py
      - ../../../streetloc/tracking/__init__.py
      - ../../../streetloc/tracking/bayes_filter.py
      - ../../../streetloc/tracking/drive_tracking.py
      - ../../../streetloc/tracking/icp_follow.py
      params:
      - data.source
      - track
      outs:
      - reports/tracked
      - reports/trajectories
  evaluate:
    foreach: ${cities}
    do:
      wdir: cities/${key}
      cmd: python -m streetloc.scale.measure ../../measured/${key}/evaluate.json -- python ../../../stages/evaluate.py
      deps:
      - reports/queries
      - reports/tracked
      - ../../../stages/evaluate.py
      - ../../../streetloc/__init__.py
      - ../../../streetloc/config/__init__.py
      - ../../../streetloc/config/conditions.py
      - ../../../streetloc/config/params.py
      - ../../../streetloc/config/variants.py
      - ../../../streetloc/core/__init__.py
      - ../../../streetloc/core/entry.py
      - ../../../streetloc/core/figures.py
      - ../../../streetloc/core/io.py
      - ../../../streetloc/core/logs.py
      - ../../../streetloc/core/protocols.py
      - ../../../streetloc/evaluation/__init__.py
      - ../../../streetloc/evaluation/metrics.py
      - ../../../streetloc/evaluation/plots.py
      - ../../../streetloc/evaluation/tables.py
      - ../../../streetloc/exact/__init__.py
      - ../../../streetloc/exact/exactmath.py
      - ../../../streetloc/imaging/__init__.py
      - ../../../streetloc/imaging/kinds.py
      - ../../../streetloc/pipeline/__init__.py
      - ../../../streetloc/pipeline/evaluate.py
      - ../../../streetloc/place/__init__.py
      - ../../../streetloc/place/modes.py
      - ../../../streetloc/sensor_models/__init__.py
      - ../../../streetloc/sensor_models/intensity.py
      - ../../../streetloc/sim/__init__.py
      - ../../../streetloc/sim/figures.py
      - ../../../streetloc/sim/odometry.py
      - ../../../streetloc/sim/world.py
      - ../../../streetloc/tracking/__init__.py
      - ../../../streetloc/tracking/bayes_filter.py
      params:
      - data.kitti.odometry
      - data.source
      - world
      outs:
      - reports/evaluate
      - reports/per_street.csv
      - reports/metrics.json:
          cache: false
      metrics:
      - reports/headline.json:
          cache: false
  collect:
    foreach: ${cities}
    do:
      cmd: python ../stages/scale_collect.py ${key}
      deps:
      - cities/${key}/params.yaml
      - cities/${key}/reports/metrics.json
      - cities/${key}/reports/simulate_metrics.json
      - cities/${key}/data/images/map/index.csv
      - ../stages/scale_collect.py
      - ../streetloc/__init__.py
      - ../streetloc/cnn/__init__.py
      - ../streetloc/cnn/microbatch.py
      - ../streetloc/cnn/network.py
      - ../streetloc/cnn/retrieval.py
      - ../streetloc/cnn/training.py
      - ../streetloc/cnn/training_images.py
      - ../streetloc/config/__init__.py
      - ../streetloc/config/conditions.py
      - ../streetloc/config/params.py
      - ../streetloc/config/variants.py
      - ../streetloc/core/__init__.py
      - ../streetloc/core/entry.py
      - ../streetloc/core/io.py
      - ../streetloc/core/logs.py
      - ../streetloc/core/protocols.py
      - ../streetloc/exact/__init__.py
      - ../streetloc/exact/exactmath.py
      - ../streetloc/exact/exacttorch.py
      - ../streetloc/icp/__init__.py
      - ../streetloc/icp/query_icp.py
      - ../streetloc/icp/registration.py
      - ../streetloc/imaging/__init__.py
      - ../streetloc/imaging/depth25d.py
      - ../streetloc/imaging/dror.py
      - ../streetloc/imaging/image_files.py
      - ../streetloc/imaging/kinds.py
      - ../streetloc/imaging/pca25d.py
      - ../streetloc/place/__init__.py
      - ../streetloc/place/knn.py
      - ../streetloc/place/localizer.py
      - ../streetloc/place/matches.py
      - ../streetloc/place/modes.py
      - ../streetloc/place/rerank.py
      - ../streetloc/place/result_tables.py
      - ../streetloc/place/scancontext.py
      - ../streetloc/scale/__init__.py
      - ../streetloc/scale/collect.py
      - ../streetloc/scale/config.py
      - ../streetloc/scale/entry.py
      - ../streetloc/sensor_models/__init__.py
      - ../streetloc/sensor_models/beams.py
      params:
      - cities.${key}
      outs:
      - results/cities/${key}.json:
          cache: false
  summary:
    cmd: python ../stages/scale_summary.py
    deps:
    - results/cities
    - ../stages/scale_summary.py
    - ../streetloc/__init__.py
    - ../streetloc/config/__init__.py
    - ../streetloc/config/conditions.py
    - ../streetloc/config/params.py
    - ../streetloc/config/variants.py
    - ../streetloc/core/__init__.py
    - ../streetloc/core/entry.py
    - ../streetloc/core/figures.py
    - ../streetloc/core/io.py
    - ../streetloc/core/logs.py
    - ../streetloc/scale/__init__.py
    - ../streetloc/scale/config.py
    - ../streetloc/scale/entry.py
    - ../streetloc/scale/summary.py
    outs:
    - results/scale.md:
        cache: false
    metrics:
    - results/scale.json:
        cache: false
    plots:
    - results/scale.png:
        cache: false
