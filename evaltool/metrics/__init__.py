"""Metrics (VLN-CE navigation metrics, DTW family, distance providers, aggregation).

Depends only on numpy and the standard library (the graph provider imports scipy lazily).
"""
