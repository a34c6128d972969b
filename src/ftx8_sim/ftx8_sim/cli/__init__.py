"""Command lines whose ``main(argv)`` the tests call in-process (``scripts/stability.py``,
``scripts/montecarlo.py`` run them): each module's docstring is its ``--help``."""
