"""One module per DVC stage, named as the stage in ``dvc.yaml``: each runs its stage from explicit
arguments. No other module imports these."""
