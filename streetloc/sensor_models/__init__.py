"""What the sensors record under weather, light and faults: LiDAR intensity, fog and rain, camera
conditions, sensor faults. Pure numpy."""
