"""Running a scenario: its setup and record (closed_loop), the compiled loop, the per-tick
Simulator, simulate(), the open-loop plant, Result and Backend.

Layer 'sim' of docs/architecture.md.
"""
