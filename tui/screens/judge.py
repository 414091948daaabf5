"""Judge pairs of a primitive's behaviour: two looping clips side by side, pick the better.

The pairs are cut from the primitive's own episodes (`core.feedback.judging`) in a worker
thread, with their pictures, so keys are handled meanwhile. `1`/`←` and `2`/`→`
store "this one is better" at once (a `judge` comparison by `person`, with the
seconds since the pair was shown); `s` skips a pair too close to call, `u`
undoes the last answer, `n` cuts new pairs from new episodes, `q` leaves.
"""

import time
from typing import Any

from PIL import Image as PILImage
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.widgets import Footer, Static

from core.common.errors import PrimerError
from core.feedback.judging import (
    Judgement,
    JudgementGone,
    judging_pairs,
    next_draw,
    segment_frames,
    store_judgement,
    undo_judgement,
)
from core.store.comparisons import Segment
from core.store.effort import CHOICES, SECONDS, log_effort
from tui.markup import lit
from tui.pictures import HOLD_TICKS, PREVIEW_FPS, thumb_width
from tui.screens.base import PrimerScreen
from tui.widgets.frame_view import FrameView

PAIRS = 10
Pair = tuple[Segment, Segment]


class JudgeScreen(PrimerScreen[None]):
    BINDINGS = [
        Binding("1,left", "judge(0)", "left is better", tooltip="the left clip is better"),
        Binding("2,right", "judge(1)", "right is better", tooltip="the right clip is better"),
        Binding("s", "skip", "can't tell", tooltip="skip a pair too close to call (nothing stored)"),
        Binding("u", "undo", "undo", tooltip="remove the last answer"),
        Binding("n", "more", "new pairs", show=False, tooltip="cut new pairs from new episodes"),
        Binding("q,escape", "back", "leave", tooltip="leave (every answer is already saved)"),
    ]
    HELP_TITLE = "Judge pairs"
    HELP_NOTES = (
        "Two clips of the primitive's own behaviour, from the same start states it meets. Pick "
        "the one closer to what you want; the reward model learns from every answer "
        "(train-reward --comparisons demo,judge, or W on the Goals screen). An answer's seconds "
        "count as human effort. The clips show no score: judge what you see."
    )

    def __init__(self, primitive: str, pairs: int = PAIRS) -> None:
        super().__init__()
        self.primitive = primitive
        self.pairs_per_batch = pairs
        self.draw = 0
        self.pairs: list[Pair] = []
        self.clips: list[tuple[list[PILImage.Image], list[PILImage.Image]]] = []
        self.index = 0
        self.answers: list[Judgement] = []
        self.skipped = 0
        self.shown_at = time.monotonic()
        self.tick = 0
        self.busy = "cutting pairs…"

    def compose(self) -> ComposeResult:
        yield Static(id="judge-title")
        with Horizontal(id="judge-body"):
            yield FrameView(self.image_cls, "[b]1[/b] left", id="judge-left")
            yield FrameView(self.image_cls, "[b]2[/b] right", id="judge-right")
        yield Static(id="judge-status")
        yield Footer()

    def on_mount(self) -> None:
        self.draw = next_draw(self.ws)
        self.views = (self.query_one("#judge-left", FrameView), self.query_one("#judge-right", FrameView))
        self.set_interval(1 / PREVIEW_FPS, self.play)
        self.show_title()
        self.load()

    @work(thread=True, exclusive=True, group="judge")
    def load(self) -> None:
        width = thumb_width(self.image_cls)
        try:
            pairs = judging_pairs(self.ws, self.primitive, self.pairs_per_batch, self.draw)
            frames = [
                tuple([PILImage.fromarray(f) for f in segment_frames(self.ws, s, width)] for s in pair)
                for pair in pairs
            ]
        except PrimerError as exc:
            self.app.call_from_thread(self._failed, str(exc))
            return
        self.app.call_from_thread(self._loaded, pairs, frames)

    def _failed(self, message: str) -> None:
        self.notify(message, severity="error")
        self.app.pop_screen()

    def _loaded(self, pairs: list[Pair], frames: list[Any]) -> None:
        self.pairs, self.clips, self.index, self.busy = pairs, frames, 0, ""
        self.show_pair()

    # -- display -------------------------------------------------------------------

    def show_pair(self) -> None:
        self.tick = 0
        self.shown_at = time.monotonic()  # an answer's seconds count from when the pair is seen
        if self.index < len(self.pairs):
            for k, seg in enumerate(self.pairs[self.index]):
                end = " · ends" if seg.ended else ""
                steps = f"steps {len(seg.prefix)}-{len(seg.prefix) + len(seg.actions)}"
                self.views[k].caption = f"[b]{k + 1}[/b] · {steps}{end}"
        else:
            for view in self.views:
                view.show(None, "")
        self.show_title()

    def show_title(self) -> None:
        n = len(self.pairs)
        at = f"pair {self.index + 1} of {n}" if self.index < n else f"all {n} pairs shown" if n else "…"
        self.query_one("#judge-title", Static).update(
            f" [b]Judge[/b] · {lit(self.primitive)} · {at} · {len(self.answers)} judged"
            f" · {self.skipped} skipped · which clip is better?"
        )
        if self.busy:
            status = f" [yellow]⏳ {self.busy}[/yellow]"
        elif self.index >= n:
            status = " every pair answered · n: new pairs from new episodes · u: undo · q: leave"
        else:
            status = " 1/← left better · 2/→ right better · s can't tell · u undo · q leave"
        self.query_one("#judge-status", Static).update(status)

    def play(self) -> None:
        if self.busy or self.index >= len(self.clips):
            return
        self.tick += 1
        for view, clip in zip(self.views, self.clips[self.index], strict=True):
            view.show(clip[min(self.tick % (len(clip) + HOLD_TICKS), len(clip) - 1)])

    # -- actions -------------------------------------------------------------------

    def spent(self) -> float:
        """Seconds on this pair, logged as human effort (a skip costs a person time too)."""
        seconds = time.monotonic() - self.shown_at
        log_effort(self.ws, CHOICES, 1, context="judge")
        log_effort(self.ws, SECONDS, seconds, context="judge")
        return seconds

    def _not_now(self) -> bool:
        """Whether there is no pair to answer now, said (a key is never dropped silently)."""
        if self.busy:
            self.notify(f"{self.busy.rstrip('…')}: answer once the clips are shown", severity="warning")
            return True
        if self.index >= len(self.pairs):
            self.notify("every pair of this batch is shown: n cuts new pairs", severity="warning")
            return True
        return False

    def action_judge(self, better: int) -> None:
        if self._not_now():
            return
        pair = self.pairs[self.index]
        seconds = self.spent()
        self.answers.append(store_judgement(self.ws, pair[better], pair[1 - better], seconds))
        self.index += 1
        self.show_pair()

    def action_skip(self) -> None:
        if self._not_now():
            return
        self.spent()
        self.skipped += 1
        self.index += 1
        self.show_pair()

    def action_undo(self) -> None:
        if self.busy:
            self.notify(f"{self.busy.rstrip('…')}: undo once the clips are shown", severity="warning")
            return
        if not self.answers:
            self.notify("nothing to undo in this session")
            return
        last = self.answers[-1]
        try:
            undo_judgement(self.ws, last)
        except JudgementGone as exc:  # removed by another command: nothing left of it to undo
            self.answers.pop()
            self.notify(str(exc), severity="warning", markup=False)
            self.show_title()  # the count of answers with it
            return
        except PrimerError as exc:  # a write refused (busy, read-only): kept, `u` tries again
            self.notify(str(exc), severity="error", markup=False)
            return
        self.answers.pop()
        # Back to the pair it answered, if it is in the current batch.
        self.index = next(
            (i for i, p in enumerate(self.pairs) if p[0] is last.better or p[1] is last.better), self.index
        )
        self.notify("the last answer was removed")
        self.show_pair()

    def action_more(self) -> None:
        if self.busy:
            self.notify(f"{self.busy.rstrip('…')}: new pairs once these are shown", severity="warning")
            return
        self.draw = max(self.draw + 1, next_draw(self.ws))
        self.busy = "cutting new pairs…"
        self.show_title()
        self.load()

    def action_back(self) -> None:
        self.app.pop_screen()
