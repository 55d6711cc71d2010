"""The pybullet simulation: the city, the robot, its sensors, the controller, wheel odometry, the drives."""
