# The city-size study's params (scale/dvc.yaml; docs/scale_and_memory.md). Each city is the
# pipeline's params (base) with its size and the settings below; streetloc/scale/config.py
# holds the schema.

base: ../params.yaml          # the pipeline params every city starts from (relative to scale/)
spacing_m: 2.0                # drives.map.spacing_m and drives.query.spacing_m of every city
memory: lean                  # lean: train.micro_batch 8, train.stream_images, localize.low_memory | base: as in base

cities:                       # name (a directory under scale/cities/): streets in size_m x size_m
  streets04: {streets: 4, size_m: 100.0}     # 2 x 2, 0.01 km² (the paper's city)
  streets10: {streets: 10, size_m: 500.0}    # 5 x 5, 0.25 km²
