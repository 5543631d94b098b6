"""Scenario files (scenario: everything a run needs, validated before it starts) and user code
named on the command line (user_code).

Layer 'config' of docs/architecture.md.
"""
