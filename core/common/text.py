"""Text that came from a file or a row, made safe to show on a terminal."""


def shown(text: str, limit: int | None = None) -> str:
    """`text` as it is safe to print: every character the terminal would act on (escape
    sequences, carriage returns, bells) written out as its Python escape, and cut at `limit`."""
    out = "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text)
    return out if limit is None or len(out) <= limit else out[: limit - 1] + "…"


def quoted(text: str, limit: int | None = None) -> str:
    """`shown(text, limit)` in single quotes, as a message quotes a name: `repr` of what
    `shown` gives would write each escape twice (`'\\x1b[31m'`)."""
    return f"'{shown(text, limit)}'"


def path_text(path: object) -> str:
    """A file or folder name as a message shows it: quoted when it is empty or begins or ends
    with a space, which would vanish from a line."""
    text = shown(str(path))
    return text if text and text.strip() == text else repr(text)


def number_text(x: float, places: int = 1, sign: bool = False) -> str:
    """`x` with `places` decimals, or in three significant digits once it is too large to read
    that way: a stored 1e308 is a short `1e+308`, never a 309-digit string a column cuts."""
    plus = "+" if sign else ""
    return f"{x:{plus}.{places}f}" if abs(x) < 1e7 else f"{x:{plus}.3g}"
