"""FT-X8 plant: rigid body, rotors, contact arm, cantilever beam and contact (numpy/scipy, compiled with numba; no rclpy)."""
