"""Start the app from the CLI: detect the terminal's pictures first, then run."""

import os
import sys
from pathlib import Path

from core.common.errors import PrimerError
from core.store.option_ends import GoalEnd
from tui.images import image_class
from tui.window import too_large

SIZE_VARIABLES = ("COLUMNS", "LINES")
"""Exported by many shells and tmux setups; `shutil.get_terminal_size`, which Textual asks,
takes them over the terminal's own size, so a 120x40 window drew at 80x24 and ignored resizes."""


def follow_the_real_window() -> None:
    """Let the terminal say its size (this process and the jobs it starts need neither)."""
    for name in SIZE_VARIABLES:
        os.environ.pop(name, None)


def check_window() -> None:
    try:
        size = os.get_terminal_size(sys.stdout.fileno())
    except OSError:
        return  # no size to go on: Textual draws at its default
    why = too_large(size.columns, size.lines)
    if why:
        raise PrimerError(why)


def run(
    workspace: Path,
    screen: str = "episodes",
    goal: str | None = None,
    episode: int | None = None,
    image_protocol: str = "auto",
    primitives: list[str] | None = None,
    segment: int = 20,
    seed: int | None = None,
    compare: Path = Path("data/compare"),
    ends: GoalEnd | None = None,
) -> int:
    follow_the_real_window()
    check_window()
    image_cls = image_class(image_protocol)  # must precede App.run()
    from tui.app import PrimerApp

    app = PrimerApp(
        workspace,
        image_cls,
        screen=screen,
        goal=goal,
        episode=episode,
        primitives=primitives,
        segment=segment,
        seed=seed,
        compare=compare,
        ends=ends,
    )
    app.run()
    return int(app.return_code or 0)
