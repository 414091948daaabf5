"""Choosing how pictures are drawn: under a multiplexer, without asking the terminal."""

import subprocess
import sys
from pathlib import Path

import pytest

from tui.images import HalfcellImage, image_class, multiplexed


@pytest.mark.parametrize(
    ("env", "inside"),
    [
        ({"TMUX": "/tmp/tmux-0/default,1,0", "TERM": "xterm-256color"}, True),
        ({"TERM": "tmux-256color"}, True),
        ({"TERM": "screen.xterm-256color"}, True),  # GNU screen, or tmux on the far side of SSH
        ({"TERM": "xterm-kitty"}, False),
        ({"TMUX": "", "TERM": "xterm"}, False),
        ({}, False),
    ],
)
def test_a_multiplexer_is_known_by_its_variables(env: dict[str, str], inside: bool) -> None:
    assert multiplexed(env) is inside


def test_under_tmux_auto_is_half_cells_and_nothing_is_sent_to_the_terminal() -> None:
    """textual-image's detection runs when its renderables are imported: under tmux they never
    are, so its kitty query (which tmux would take as the pane's title) is never written."""
    probe = (
        "import sys; from tui.images import image_class, HalfcellImage; "
        "c = image_class('auto', {'TMUX': 'x'}); "
        "print(c is HalfcellImage, 'textual_image.renderable' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert out == ["True", "False"]


def test_an_explicit_protocol_is_taken_under_tmux_too() -> None:
    assert image_class("halfcell", {"TMUX": "x"}) is HalfcellImage
    assert image_class("unicode", {"TMUX": "x"}).__name__ == "UnicodeImage"
    with pytest.raises(ValueError, match="image protocol must be one of"):
        image_class("ascii")
