stages:
  simulate:
    cmd: python stages/simulate.py
    deps:
    - stages/simulate.py
    - streetloc/__init__.py
    - streetloc/conditions.py
    - streetloc/controller.py
    - streetloc/drive.py
    - streetloc/entry.py
    - streetloc/exactmath.py
    - streetloc/executor.py
    - streetloc/faults.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/logs.py
    - streetloc/odometry.py
    - streetloc/params.py
    - streetloc/plots.py
    - streetloc/robot.py
    - streetloc/sensors.py
    - streetloc/simulate.py
    - streetloc/variants.py
    - streetloc/weather.py
    - streetloc/world.py
    params:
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
    - streetloc/conditions.py
    - streetloc/depth25d.py
    - streetloc/dror.py
    - streetloc/entry.py
    - streetloc/exactmath.py
    - streetloc/executor.py
    - streetloc/ihs.py
    - streetloc/images.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/logs.py
    - streetloc/params.py
    - streetloc/pca25d.py
    - streetloc/plots.py
    - streetloc/sensors.py
    - streetloc/variants.py
    - streetloc/weather.py
    - streetloc/world.py
    params:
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
    - streetloc/cnn.py
    - streetloc/conditions.py
    - streetloc/entry.py
    - streetloc/exactmath.py
    - streetloc/exacttorch.py
    - streetloc/executor.py
    - streetloc/imagestore.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/logs.py
    - streetloc/microbatch.py
    - streetloc/params.py
    - streetloc/protocols.py
    - streetloc/train.py
    - streetloc/variants.py
    - streetloc/weather.py
    params:
    - train
    - executor
    outs:
    - models
    - reports/train:
        cache: false
  localize:
    cmd: python stages/localize.py
    deps:
    - stages/localize.py
    - data/raw
    - data/images
    - models
    - streetloc/__init__.py
    - streetloc/cnn.py
    - streetloc/conditions.py
    - streetloc/depth25d.py
    - streetloc/dror.py
    - streetloc/entry.py
    - streetloc/exactmath.py
    - streetloc/exacttorch.py
    - streetloc/executor.py
    - streetloc/ihs.py
    - streetloc/images.py
    - streetloc/imagestore.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/knn.py
    - streetloc/localize.py
    - streetloc/logs.py
    - streetloc/microbatch.py
    - streetloc/params.py
    - streetloc/pca25d.py
    - streetloc/plots.py
    - streetloc/protocols.py
    - streetloc/refine.py
    - streetloc/scancontext.py
    - streetloc/sensors.py
    - streetloc/train.py
    - streetloc/variants.py
    - streetloc/weather.py
    - streetloc/world.py
    params:
    - localize
    - train.seed
    - train.threads
    - train.split_train_fraction
    - train.split_seed
    outs:
    - data/features
    - data/neighbours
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
    - data/features
    - streetloc/__init__.py
    - streetloc/cnn.py
    - streetloc/conditions.py
    - streetloc/depth25d.py
    - streetloc/dror.py
    - streetloc/entry.py
    - streetloc/exactmath.py
    - streetloc/exacttorch.py
    - streetloc/executor.py
    - streetloc/icptrack.py
    - streetloc/ihs.py
    - streetloc/images.py
    - streetloc/imagestore.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/knn.py
    - streetloc/localize.py
    - streetloc/logs.py
    - streetloc/microbatch.py
    - streetloc/odometry.py
    - streetloc/params.py
    - streetloc/pca25d.py
    - streetloc/plots.py
    - streetloc/protocols.py
    - streetloc/refine.py
    - streetloc/scancontext.py
    - streetloc/sensors.py
    - streetloc/track.py
    - streetloc/tracking.py
    - streetloc/train.py
    - streetloc/variants.py
    - streetloc/weather.py
    - streetloc/world.py
    params:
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
    - streetloc/cnn.py
    - streetloc/conditions.py
    - streetloc/depth25d.py
    - streetloc/dror.py
    - streetloc/entry.py
    - streetloc/evaluate.py
    - streetloc/exactmath.py
    - streetloc/exacttorch.py
    - streetloc/executor.py
    - streetloc/ihs.py
    - streetloc/images.py
    - streetloc/imagestore.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/knn.py
    - streetloc/localize.py
    - streetloc/logs.py
    - streetloc/metrics.py
    - streetloc/microbatch.py
    - streetloc/odometry.py
    - streetloc/params.py
    - streetloc/pca25d.py
    - streetloc/plots.py
    - streetloc/protocols.py
    - streetloc/refine.py
    - streetloc/scancontext.py
    - streetloc/sensors.py
    - streetloc/track.py
    - streetloc/train.py
    - streetloc/variants.py
    - streetloc/weather.py
    - streetloc/world.py
    params:
    - world
    outs:
    - reports/evaluate:
        cache: false
    - reports/per_street.csv:
        cache: false
    metrics:
    - reports/metrics.json:
        cache: false
  robustness:
    cmd: python stages/robustness.py
    deps:
    - stages/robustness.py
    - data/raw/map
    - data/raw/query
    - data/images/map
    - data/features
    - reports/queries
    - reports/tracked
    - models
    - streetloc/__init__.py
    - streetloc/cnn.py
    - streetloc/conditions.py
    - streetloc/controller.py
    - streetloc/depth25d.py
    - streetloc/drive.py
    - streetloc/dror.py
    - streetloc/entry.py
    - streetloc/evaluate.py
    - streetloc/exactmath.py
    - streetloc/exacttorch.py
    - streetloc/executor.py
    - streetloc/faults.py
    - streetloc/icptrack.py
    - streetloc/ihs.py
    - streetloc/images.py
    - streetloc/imagestore.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/knn.py
    - streetloc/localize.py
    - streetloc/logs.py
    - streetloc/metrics.py
    - streetloc/microbatch.py
    - streetloc/odometry.py
    - streetloc/params.py
    - streetloc/pca25d.py
    - streetloc/plots.py
    - streetloc/protocols.py
    - streetloc/refine.py
    - streetloc/robot.py
    - streetloc/robustness.py
    - streetloc/scancontext.py
    - streetloc/sensors.py
    - streetloc/simulate.py
    - streetloc/track.py
    - streetloc/tracking.py
    - streetloc/train.py
    - streetloc/variants.py
    - streetloc/weather.py
    - streetloc/world.py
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
    - localize
    - track
    - train.seed
    - train.threads
    - robustness
    - executor
    outs:
    - data/robustness
    - reports/robustness:
        cache: false
  robustness_summary:
    cmd: python stages/robustness_summary.py
    deps:
    - stages/robustness_summary.py
    - reports/metrics.json
    - reports/robustness
    - streetloc/__init__.py
    - streetloc/conditions.py
    - streetloc/entry.py
    - streetloc/exactmath.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/logs.py
    - streetloc/params.py
    - streetloc/plots.py
    - streetloc/robustness_summary.py
    - streetloc/variants.py
    - streetloc/weather.py
    - streetloc/world.py
    params:
    - robustness
    outs:
    - reports/robustness_plots:
        cache: false
    metrics:
    - reports/robustness.json:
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
    - streetloc/conditions.py
    - streetloc/entry.py
    - streetloc/exactmath.py
    - streetloc/intensity.py
    - streetloc/io.py
    - streetloc/logs.py
    - streetloc/params.py
    - streetloc/report.py
    - streetloc/variants.py
    - streetloc/weather.py
    params:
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
