"""Stored and error text inside Textual markup.

Names, policies and sources come from rows and files, and error messages quote
what they refused; any of them may hold `[/b]` or `[link=...]`, which markup would
act on (an unmatched closing tag raises, and the app ends). `lit` is how such text
enters a markup string: brackets escaped, control characters written out, cut short.
"""

import re

from core.common.text import shown

_BEFORE_BRACKET = re.compile(r"\\(?=\[)|\\$")
ZERO_WIDTH = "\u200b"


def lit(value: object, limit: int = 200) -> str:
    """`value` as literal text in markup read by Textual's parser or by Rich's (tables' cells).

    Every bracket is escaped, not only those that look like tags (Rich's `escape`): Textual's
    parser reads an unclosed `[/` as a closing tag and raises. A backslash of the text itself
    just before a bracket (or at its end, before the markup's next tag) would escape the escape
    in Rich's parser and not in Textual's: a zero-width space after it keeps it plain text in
    both, and shows nothing."""
    text = _BEFORE_BRACKET.sub("\\\\" + ZERO_WIDTH, shown(str(value), limit))
    return text.replace("[", "\\[")
