"""Reading and writing files: TOML with units (toml_reader, units), atomic writes, JSON values,
numba's kernel cache. The bottom layer: imports nothing of excavsim.

Layer 'files' of docs/architecture.md.
"""
