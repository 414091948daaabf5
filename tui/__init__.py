"""Primer's terminal app. It talks to the engine only through `core`'s public API."""
