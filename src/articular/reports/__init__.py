"""Pictures and tables: offscreen PNG maps and curves (matplotlib, Agg), CSV and JSON.

Everything here is imported lazily by the callers; numerics never import matplotlib.
"""
