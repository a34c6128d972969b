"""Monte Carlo and grid studies over the Section 4 scenarios, on a distributed engine.

Pieces, in the order a study flows through them:

* :mod:`.spec`      the study file and its strict validation (exit 2 on a bad one)
* :mod:`.sampling`  grid / random / Latin-hypercube points and the runs they make
* :mod:`.configs`   strict validation of config copies, the per-run copies a worker writes
* :mod:`.engine`    Dask distributed (LocalCluster or a running scheduler), or a process pool
* :mod:`.runner`    one run on a worker: batch runner, metrics, stability and safety flags
* :mod:`.store`     the resumable run log and the ``samples.parquet`` table
* :mod:`.maps`      AA/FA ratio and stable-region heat maps, the summary tables
* :mod:`.driver`    all of it for one study (``scripts/montecarlo.py``); ``ftx8_sim.sweep`` is a grid
  study through the same driver pieces
"""
