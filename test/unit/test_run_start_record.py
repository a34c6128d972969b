"""A late or missing run start makes the record unclean (the record logic, no DDS)."""
import math

import pytest



@pytest.mark.unit
def test_a_late_or_missing_run_start_makes_the_record_unclean():
    from ftx8_sim.run_status import merge_stats, status_of
    base = {"ftx8_sim": {"rejected": {}, "failsafe_s": 0.0, "slips": 0}}
    adm = lambda lag: {"admittance": {"rejected": {}, "failsafe_s": 0.0, "slips": 0, "start_lag_s": lag,  # noqa: E731
                                      "start_lag_limit_s": 0.12}}
    assert status_of(merge_stats(base)) == "ok"                       # lock-step / batch: no such key
    assert status_of(merge_stats({**base, **adm(0.002)})) == "ok"
    rec = merge_stats({**base, **adm(0.5)})
    assert rec["start_lag_s"] == 0.5 and "500 ms late" in status_of(rec)
    assert "never reached the admittance" in status_of(merge_stats({**base, **adm(None)}))
    assert math.isinf(merge_stats(base).get("start_lag_limit_s", math.inf))
