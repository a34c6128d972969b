"""The node runtime: run parameters, the node base, the process main loop (these need rclpy), and the
pieces that do not (stamp rules and step clock ``timing``, the in-process bus ``localbus``, the
publisher watch ``integrity``, domain claims ``domains``, run identities ``runs``, real-time
settings ``rt``, exit codes ``exits``). Import the submodule you need: this face imports nothing,
so the rclpy-free ones stay importable without rclpy.
"""
