"""Environments: building them, what Primer knows of each (env kits), thumbnails.

This layer knows nothing of workspaces.
"""
