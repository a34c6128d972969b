"""rclpy nodes of ftx8_sim: the plant-and-beam simulator and the stand-in hardware bridge."""
