"""Text fields of the app's dialogs, bounded.

A field takes at most `MAX_FIELD` characters: every value typed into one (a name, a count, a
list of components) is far shorter, and Textual re-measures a field on every key, so a paste
of a hundred thousand characters into an unbounded one would take minutes of CPU.
"""

from typing import Any

from textual.widgets import Input

MAX_FIELD = 200


def field(*args: Any, **kwargs: Any) -> Input:
    """An `Input` of at most `MAX_FIELD` characters (unless told otherwise)."""
    kwargs.setdefault("max_length", MAX_FIELD)
    return Input(*args, **kwargs)
