"""Figures of results (plots): one-run overviews and the figure helpers of the paper reproduction.

Layer 'viz' of docs/architecture.md.
"""
