"""How large a window the app draws in."""

MAX_COLUMNS, MAX_LINES = 2000, 1000
"""The largest window the app draws in. The widest real terminals (an 8K screen, a small font)
are some 1,500 x 400; a full frame at 2000x1000 is some 15 MB of output, while a 5000x5000
pseudo-terminal took 400 MB and did not leave in 90 s. The app refuses to start in a larger
window, and one grown larger while it runs is drawn in its top-left corner."""


def too_large(columns: int, lines: int) -> str:
    """'' if the app can draw in a window this size, else a sentence saying why not."""
    if columns <= MAX_COLUMNS and lines <= MAX_LINES:
        return ""
    return (
        f"the terminal is {columns}x{lines} cells; the app draws in at most {MAX_COLUMNS}x{MAX_LINES}"
        " (make the window smaller or the font larger)"
    )
