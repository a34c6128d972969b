"""The benchmark harnesses behind ``scripts/bench/`` (their command lines and what they print are
documented there): ``floor`` the zero-work replica of the per-node lock-step graph, ``graph`` the
node graph's runs and their comparison with the lock-step one, ``bag`` the recorder's load
publisher and loss count, ``rates`` the free-running controllers against a plant driver, ``plant``
the plant step's timing. Speed targets are printed by the scripts, never asserted."""
