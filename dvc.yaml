stages:
  simulate:
    cmd: python stages/simulate.py
    deps:
      - stages/simulate.py
      - streetloc/params.py
      - streetloc/variants.py
      - streetloc/exactmath.py
      - streetloc/entry.py
      - streetloc/logs.py
      - streetloc/conditions.py
      - streetloc/world.py
      - streetloc/robot.py
      - streetloc/sensors.py
      - streetloc/controller.py
      - streetloc/drive.py
      - streetloc/faults.py
      - streetloc/simulate.py
      - streetloc/plots.py
      - streetloc/io.py
      - streetloc/__init__.py
    params:
      - world
      - robot
      - lidar
      - camera
      - controller
      - drives
      - sim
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
      - streetloc/params.py
      - streetloc/variants.py
      - streetloc/exactmath.py
      - streetloc/entry.py
      - streetloc/logs.py
      - streetloc/conditions.py
      - streetloc/pca25d.py
      - streetloc/ihs.py
      - streetloc/depth25d.py
      - streetloc/images.py
      - streetloc/plots.py
      - streetloc/io.py
      - streetloc/__init__.py
      - streetloc/world.py
    params:
      - images
    outs:
      - data/images
      - reports/images:
          cache: false
  train:
    cmd: python stages/train.py
    deps:
      - stages/train.py
      - data/images
      - streetloc/params.py
      - streetloc/variants.py
      - streetloc/exactmath.py
      - streetloc/entry.py
      - streetloc/logs.py
      - streetloc/conditions.py
      - streetloc/cnn.py
      - streetloc/exacttorch.py
      - streetloc/protocols.py
      - streetloc/train.py
      - streetloc/io.py
      - streetloc/__init__.py
    params:
      - train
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
      - streetloc/params.py
      - streetloc/variants.py
      - streetloc/exactmath.py
      - streetloc/entry.py
      - streetloc/logs.py
      - streetloc/conditions.py
      - streetloc/cnn.py
      - streetloc/exacttorch.py
      - streetloc/knn.py
      - streetloc/protocols.py
      - streetloc/train.py
      - streetloc/localize.py
      - streetloc/images.py
      - streetloc/pca25d.py
      - streetloc/ihs.py
      - streetloc/depth25d.py
      - streetloc/scancontext.py
      - streetloc/refine.py
      - streetloc/io.py
      - streetloc/__init__.py
      - streetloc/plots.py
      - streetloc/world.py
    params:
      - localize
      - train.seed
      - train.threads
      - train.split_train_fraction
      - train.split_seed
    outs:
      - data/features
      - reports/queries:
          cache: false
      - reports/trajectories:
          cache: false
  evaluate:
    cmd: python stages/evaluate.py
    deps:
      - stages/evaluate.py
      - reports/queries
      - streetloc/params.py
      - streetloc/variants.py
      - streetloc/exactmath.py
      - streetloc/entry.py
      - streetloc/logs.py
      - streetloc/conditions.py
      - streetloc/evaluate.py
      - streetloc/cnn.py
      - streetloc/exacttorch.py
      - streetloc/knn.py
      - streetloc/train.py
      - streetloc/localize.py
      - streetloc/images.py
      - streetloc/pca25d.py
      - streetloc/ihs.py
      - streetloc/depth25d.py
      - streetloc/scancontext.py
      - streetloc/refine.py
      - streetloc/metrics.py
      - streetloc/protocols.py
      - streetloc/plots.py
      - streetloc/world.py
      - streetloc/io.py
      - streetloc/__init__.py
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
      - models
      - streetloc/params.py
      - streetloc/variants.py
      - streetloc/exactmath.py
      - streetloc/entry.py
      - streetloc/logs.py
      - streetloc/conditions.py
      - streetloc/world.py
      - streetloc/robot.py
      - streetloc/sensors.py
      - streetloc/controller.py
      - streetloc/drive.py
      - streetloc/faults.py
      - streetloc/simulate.py
      - streetloc/pca25d.py
      - streetloc/ihs.py
      - streetloc/depth25d.py
      - streetloc/images.py
      - streetloc/cnn.py
      - streetloc/exacttorch.py
      - streetloc/knn.py
      - streetloc/protocols.py
      - streetloc/train.py
      - streetloc/localize.py
      - streetloc/scancontext.py
      - streetloc/refine.py
      - streetloc/metrics.py
      - streetloc/evaluate.py
      - streetloc/robustness.py
      - streetloc/io.py
      - streetloc/__init__.py
      - streetloc/plots.py
    params:
      - world
      - robot
      - lidar
      - camera
      - controller
      - drives.query
      - sim
      - images
      - localize
      - train.seed
      - train.threads
      - robustness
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
      - streetloc/params.py
      - streetloc/variants.py
      - streetloc/exactmath.py
      - streetloc/entry.py
      - streetloc/logs.py
      - streetloc/conditions.py
      - streetloc/plots.py
      - streetloc/io.py
      - streetloc/__init__.py
      - streetloc/world.py
      - streetloc/robustness_summary.py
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
      - streetloc/params.py
      - streetloc/variants.py
      - streetloc/exactmath.py
      - streetloc/entry.py
      - streetloc/logs.py
      - streetloc/conditions.py
      - streetloc/report.py
      - streetloc/io.py
      - streetloc/__init__.py
    params:
      - world
      - robot
      - lidar
      - camera
      - controller
      - drives
      - sim
      - images
      - train
      - localize
      - robustness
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
