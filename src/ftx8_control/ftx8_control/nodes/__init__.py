"""rclpy nodes of ftx8_control: observer, admittance (FA | AA), MRAC position, attitude/allocation."""
