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

plots:
  - reports/simulate/city_map.png
  - reports/simulate/conditions.png
  - reports/images/fig8_panel.png
  - reports/simulate/street_1.png
  - reports/simulate/street_2.png
  - reports/simulate/street_3.png
  - reports/simulate/street_4.png
