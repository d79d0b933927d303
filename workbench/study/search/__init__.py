"""Ask by search: a space of points, each a cell the engine runs, scored by an objective.

`space` (parameters and how a point sets a scenario or a controller), `objective` (a metric
over axes and seeds), `optuna_driver` (samplers, the SQLite-stored study, the ask/tell
rounds), `evaluate` (a trial's cells through the engine's parts), `run` (the search under
the output directory's lock), and its uses `tune` and `stress`.
"""
