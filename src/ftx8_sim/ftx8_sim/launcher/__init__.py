"""The process supervisor behind ``scripts/launch.py`` (its command line and behaviour are documented there).

Split by job: ``args`` (the command line and its checks), ``run_file`` (the processes of a layout
and the run file every node reads), ``children`` (starting, reading and reaping the node
processes), ``output`` (what of their lines the launcher prints), ``live`` (the Foxglove live view
and the registration for ``--run latest``), ``record`` (the run record merged from the simulator's
metrics and every node's stats) and ``supervise`` (the run from start to exit code).
"""
