"""Batches: a base scenario varied by cases, sweeps, zips and Monte Carlo draws (``docs/batches.md``).

- :mod:`cosim.batch.keys`: dotted keys into a scenario;
- :mod:`cosim.batch.schema`: the batch file's own keys;
- :mod:`cosim.batch.monte_carlo`, :mod:`cosim.batch.expansion`: the runs and their names;
- :mod:`cosim.batch.runs`: each run validated, prepared and given its id;
- :mod:`cosim.batch.loop`, :mod:`cosim.batch.summary`: running them, resumably, and ``summary.csv``;
- :mod:`cosim.batch.executors`: where they run (a local process pool, or Dask).
"""
