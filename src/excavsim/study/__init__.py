"""Sweeps: variants of a scenario (variation), run on workers (batch), stored in chunks (store),
summarised in a figure (figures).

Layer 'study' of docs/architecture.md.
"""
