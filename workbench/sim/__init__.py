"""The simulation: vehicle model (Table 2, eqs. 1-8, RK4), noise, references, validated
scenarios, the closed-loop runner, traces and metrics, and the controller registry.

Imports only `controllers` and itself; it knows nothing of studies, reports or the CLI.
"""
