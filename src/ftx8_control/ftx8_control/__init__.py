"""ftx8 controller chain: observer, admittance (FA, AA), MRAC position control, attitude/rate and allocation (numpy/scipy, compiled with numba; no rclpy)."""
