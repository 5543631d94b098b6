"""Figures of merit of a run (metrics) and how a run is scored on its windows (scoring).

Layer 'analysis' of docs/architecture.md.
"""
