"""The report: tables (pandas, intervals), figures (matplotlib SVG) and HTML (Jinja2).

Reads results (data/runs.csv, data/manifest.json) only: never runs a simulation.
"""
