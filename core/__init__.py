"""Primer's engine: workspaces, episodes, exact replay, goals and labels.

This package never imports `textual` or `rich`, so every capability is reachable
headlessly from the CLI, scripts and tests.
"""

__version__ = "0.1.0"
