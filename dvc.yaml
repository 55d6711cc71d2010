stages:
  simulate:
    cmd: python stages/simulate.py
    deps:
      - stages/simulate.py
      - streetloc/params.py
      - streetloc/conditions.py
      - streetloc/world.py
      - streetloc/robot.py
      - streetloc/sensors.py
      - streetloc/controller.py
      - streetloc/drive.py
      - streetloc/simulate.py
      - streetloc/plots.py
      - streetloc/io.py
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
      - streetloc/conditions.py
      - streetloc/pca25d.py
      - streetloc/ihs.py
      - streetloc/depth25d.py
      - streetloc/images.py
      - streetloc/plots.py
      - streetloc/io.py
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
      - streetloc/conditions.py
      - streetloc/cnn.py
      - streetloc/protocols.py
      - streetloc/train.py
      - streetloc/io.py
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
      - streetloc/conditions.py
      - streetloc/cnn.py
      - streetloc/knn.py
      - streetloc/protocols.py
      - streetloc/train.py
      - streetloc/localize.py
      - streetloc/io.py
    params:
      - localize
      - train.seed
      - train.threads
      - train.split_train_fraction
      - train.split_seed
    outs:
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
      - streetloc/conditions.py
      - streetloc/evaluate.py
      - streetloc/localize.py
      - streetloc/metrics.py
      - streetloc/protocols.py
      - streetloc/plots.py
      - streetloc/world.py
      - streetloc/io.py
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
  report:
    cmd: python stages/report.py
    deps:
      - stages/report.py
      - reports/metrics.json
      - reports/per_street.csv
      - streetloc/params.py
      - streetloc/conditions.py
      - streetloc/report.py
      - streetloc/io.py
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
