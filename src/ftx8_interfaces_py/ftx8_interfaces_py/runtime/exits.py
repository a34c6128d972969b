"""Process exit codes of ftx8 nodes and the exception that stops a graph (no rclpy: the launcher and
the checkers read them too).

0 done or stopped by SIGINT/SIGTERM, 2 bad parameters, 3 lock-step timeout, 4 failsafe stop,
5 integrity stop (a foreign publisher on an input, another graph on the domain), 1 any other error.
"""
from __future__ import annotations



EXIT_OK, EXIT_ERROR, EXIT_CONFIG, EXIT_TIMEOUT, EXIT_FAILSAFE, EXIT_INTEGRITY = 0, 1, 2, 3, 4, 5


#: what a node's exit code means (launch.py names it when a node dies)
EXIT_MEANING = {EXIT_ERROR: "error", EXIT_CONFIG: "configuration error", EXIT_TIMEOUT: "lock-step timeout",
                EXIT_FAILSAFE: "failsafe stop", EXIT_INTEGRITY: "integrity stop"}


class GraphStop(Exception):
    """Raised inside the node to end the process with ``code`` (caught by the callback wrapper)."""

    def __init__(self, code: int, message: str = ""):
        super().__init__(message)
        self.code = code
