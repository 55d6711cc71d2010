"""Point-to-plane ICP (Open3D): registration, and refining a mode's matches with the query's cloud."""
