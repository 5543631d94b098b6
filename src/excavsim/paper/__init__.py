"""The reproduction of the paper's Section 4: its runs, claims and Figs. 5-12 (reproduce).

Layer 'paper' of docs/architecture.md.
"""
