"""Stored and error text inside Textual markup.

Names, policies and sources come from rows and files, and error messages quote
what they refused; any of them may hold `[/b]` or `[link=...]`, which markup would
act on (an unmatched closing tag raises, and the app ends). `lit` is how such text
enters a markup string: brackets escaped, control characters written out, cut short.
"""

from core.common.text import shown


def lit(value: object, limit: int = 200) -> str:
    # Every bracket escaped, not only those that look like tags (Rich's `escape`): Textual's
    # parser reads an unclosed `[/` as a closing tag and raises.
    return shown(str(value), limit).replace("[", "\\[")
