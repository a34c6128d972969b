"""The run record's integrity fields (ftx8_sim.run_status): a loss of command is counted, named in
the status and makes the run not clean."""
from ftx8_sim import run_status


def test_merge_stats_keeps_the_longest_command_gap_and_the_vehicles_reaction():
    stats = {"ftx8_sim": dict(rejected={"/ftx8/rotor_cmd": 0}, failsafe_s=0.0, slips=1, command_lost_s=4.02,
                              command_loss_reaction="hold"),
             "attitude": dict(rejected={"/ftx8/odom": 2}, failsafe_s=0.5, slips=0)}
    m = run_status.merge_stats(stats)
    assert m["command_lost_s"] == 4.02 and m["command_loss_reaction"] == "hold"
    assert m["failsafe_s"] == 0.5 and m["slips"] == 1 and m["rejected"] == {"/ftx8/rotor_cmd": 0, "/ftx8/odom": 2}
    assert set(run_status.INTEGRITY_KEYS) - {"status"} <= set(m)


def test_a_run_with_a_loss_of_command_is_not_clean_and_its_status_says_what_the_vehicle_did():
    rec = dict(failsafe_s=0.0, rejected={}, slips=0, command_lost_s=4.023, command_loss_reaction="land")
    st = run_status.status_of(rec)
    assert st == "command lost 4.023 s (the vehicle flew its own land)"
    assert run_status.notes(dict(rec, status=st, sim_s=40.0))[0].startswith("RUN NOT CLEAN: command lost")


def test_a_late_command_without_a_loss_is_counted_but_clean():
    """command_lost_s also records the gaps that stayed within the hold (no reaction): clean."""
    m = run_status.merge_stats({"ftx8_sim": dict(command_lost_s=0.127, command_loss_reaction="none")})
    assert m["command_lost_s"] == 0.127 and m["command_loss_reaction"] == "none"
    assert run_status.status_of(dict(m, failsafe_s=0.0)) == "ok"
    assert run_status.merge_stats({})["command_loss_reaction"] == "none"
