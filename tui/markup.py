"""Stored and error text inside Textual markup.

Names, policies and sources come from rows and files, and error messages quote
what they refused; any of them may hold `[/b]` or `[link=...]`, which markup would
act on (an unmatched closing tag raises, and the app ends). `lit` is how such text
enters a markup string: brackets escaped, control characters written out, cut short.
"""

from rich.markup import escape

from core.text import shown


def lit(value: object, limit: int = 200) -> str:
    return escape(shown(str(value), limit))
