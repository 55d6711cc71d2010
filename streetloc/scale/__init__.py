"""The city-size study (``scale/dvc.yaml``): the pipeline's own stages run in cities of growing
size, one directory per city, and their figures gathered into one table and plot."""
