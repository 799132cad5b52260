"""ROS-free core: models, controllers, simulation and metrics (numpy only, no rclpy)."""
