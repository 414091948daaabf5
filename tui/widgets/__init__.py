"""Reusable widgets of the Primer app."""
