"""Comma-separated lists as a person types them on a command line or in a field."""

from core.common.errors import PrimerError
from core.common.text import quoted


def comma_list(text: str, what: str) -> tuple[str, ...]:
    """The items of `text`, each stripped of the spaces around it; empty text has none. An empty
    item (`a,,b`, or a comma at an end) is refused, naming `what`: a name left out between two
    commas is a slip more often than a wish, and dropping it unsaid would run something else."""
    if not text.strip():
        return ()
    parts = tuple(p.strip() for p in text.split(","))
    if not all(parts):
        raise PrimerError(f"{what} {quoted(text, 80)} has an empty entry: give each one, separated by commas")
    return parts
