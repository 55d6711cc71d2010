"""streetloc: a 4-wheel robot localized from 3D data in a simulated city.

Fixed thread counts are part of reproducibility: OpenMP reductions (Open3D's ICP) and
oneMKL's results depend on how many threads share the work, and a library reads these
variables once, when it is loaded. They are pinned here, before any module of the package
imports numpy, torch or Open3D; torch's own count is then set explicitly from
``train.threads`` (``cnn.set_deterministic``), whatever the machine's number of cores.
"""

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_var] = "1"
