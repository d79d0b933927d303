"""Studies: sets of cells (scenario x controller spec x seeds) and how they run.

Plans and grids, tasks, executors (process pool, Dask), the resumable results cache and
provenance. Imports `workbench.sim` and `controllers`; never the report or the CLI.
"""
