"""Pipelines: library verbs that read files, run the numerics and write results.

These are what the CLI calls; the numerics they use stay free of file I/O.
"""
