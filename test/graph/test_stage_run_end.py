"""A free-running controller node's run figures end where the simulator says the run ends.

After the simulator's last step (``/ftx8/sim/status`` done = 1) its topics stop and every controller
falls, correctly, into its failsafe until the launcher stops it. That is after the run: the node's
``run_stats`` (failsafe time, slips, rejected) and ``LOOP`` figures are frozen at the announcement,
so a clean run is not reported unclean by its own end. Real rclpy node, no traffic needed.
"""
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.parameter import Parameter  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

pytestmark = pytest.mark.graph


def _status(done: float) -> Float64MultiArray:
    return Float64MultiArray(data=[40.0, 40000.0, 1.0, done])


def test_figures_freeze_at_the_simulators_done_and_not_before(ros_domain):
    from ftx8_control.nodes.stages import ObserverNode
    rclpy.init(domain_id=ros_domain)
    node = None
    try:
        node = ObserverNode(parameter_overrides=[Parameter("mode", value="free")])
        dt, mode = node.dt, node.mode              # the free-running stepping (stage_modes.FreeStage)
        mode._on_sim_status(_status(1.0))          # not started yet: nothing to freeze
        assert mode.final is None
        mode.running, node.failsafe_count, node.n_steps = True, 3, 10
        mode.kernels0 = {}
        mode._on_sim_status(_status(0.0))          # a progress message, not the end
        assert mode.final is None
        assert node.run_stats()["failsafe_s"] == pytest.approx(3 * dt)
        mode._on_sim_status(_status(1.0))
        assert mode.final is not None
        node.failsafe_count += 250                 # what the failsafe after the end would add
        mode.clock.slips += 2
        assert node.run_stats()["failsafe_s"] == pytest.approx(3 * dt)
        assert node.run_stats()["slips"] == 0
        assert node.loop_summary()["failsafe_steps"] == 3
        mode._on_sim_status(_status(1.0))          # a repeated end does not move the freeze
        assert node.loop_summary()["failsafe_steps"] == 3
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def test_the_simulator_announces_the_end_before_its_metrics_and_log(ros_domain):
    """The controllers freeze their figures on the end; the simulator computes the metrics and writes
    the log (120-140 ms for a 40-s run with --log, no measurement meanwhile) only after announcing
    it, or the controllers in other processes fell into their failsafe before they heard."""
    import time

    from ftx8_sim.nodes.sim_node import SimNode
    rclpy.init(domain_id=ros_domain)
    node = None
    try:
        node = SimNode(parameter_overrides=[Parameter("mode", value="free")])
        order = []
        node._progress = lambda t, done: order.append(("end announced" if done else "progress"))

        def finish(**fields):
            order.append("metrics and log")
            return dict(fields, rtf=1.0, latency=dict(median_us=0.0, p99_us=0.0))
        node.record.finish = finish
        node.t_wall_start = time.monotonic()
        node.finish()
        assert order == ["end announced", "metrics and log"]
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
