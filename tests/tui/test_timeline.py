"""The timeline draws every cell of every line, and a labelled range without gaps at any width."""

import pytest

from tui.widgets.timeline import EMPTY, POSITIVE, Timeline


@pytest.mark.parametrize("frames,width", [(101, 120), (101, 80), (1001, 120), (7, 80), (120, 120)])
def test_a_range_has_no_gaps_and_every_step_has_a_cell(frames: int, width: int) -> None:
    t = Timeline()
    t.length = frames - 1
    t.labels = {s: True for s in range(36 % frames, min(frames, 57))}
    colours = t.colours(width)
    marked = [i for i, c in enumerate(colours) if c == POSITIVE]
    assert marked == list(range(marked[0], marked[-1] + 1))
    cells = [t.span(c, width) for c in range(width)]
    assert set().union(*map(set, cells)) == set(range(frames))
    for step in range(frames):
        assert step in t.span(t.bucket_of(step, width), width)
    if frames > 60:
        assert colours[0] == EMPTY and colours[-1] == EMPTY


def test_the_probability_line_fills_its_width() -> None:
    t = Timeline()
    t.length = 100
    for probs in (None, [0.5] * 101):
        t.set_probs(probs)
        for width in (20, 80, 200):
            line = t.prob_line(width)
            assert line.cell_length == width and len(line.text) == width
