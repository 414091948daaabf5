"""The label screen: a frame large, its neighbours, and the goal's labels on a timeline.

Labels are written the moment their key is pressed; the undo stack holds what
each frame held before. Frames come from the engine's cache; missing ones are
rendered in a worker thread, and a window around the cursor is prefetched so
that stepping through frames stays instant.
"""

import contextlib
import time

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.css.query import NoMatches
from textual.events import Key
from textual.widgets import Footer, Static
from textual.worker import get_current_worker

from core.common.errors import PrimerError
from core.common.text import number_text, quoted, shown
from core.feedback.prob_worker import GoalProbabilities
from core.store.effort import KEYSTROKES, SECONDS, log_effort
from core.store.episodes import EpisodeInfo, get_episode, list_episodes
from core.store.goals import Goal, get_goal, labelable_steps, latest_discriminator
from core.store.labels import (
    Change,
    label_counts,
    labels_fingerprint,
    list_labels,
    restore_labels,
    set_labels,
    undo_summary,
)
from tui.images import halfcell_lines
from tui.markup import lit
from tui.pictures import MAIN_SIZE, THUMB_SIZE
from tui.screens.base import PrimerScreen
from tui.widgets.filmstrip import Filmstrip
from tui.widgets.frame_view import FrameView
from tui.widgets.status_line import StatusLine
from tui.widgets.timeline import COMPUTING, NO_DISCRIMINATOR, UNREADABLE, Timeline

PREFETCH_BEHIND = 30
PREFETCH_AHEAD = 60
IDLE_CAP_S = 30.0  # a pause longer than this is not counted as labelling time


class LabelScreen(PrimerScreen[None]):
    """Label frames of one episode for one goal."""

    BINDINGS = [
        Binding("right", "move(1)", "next frame", show=False),
        Binding("left", "move(-1)", "previous frame", show=False),
        Binding("shift+right,]", "move(10)", "ten frames on", show=False),
        Binding("shift+left,[", "move(-10)", "ten frames back", show=False),
        Binding("home", "jump(0)", "first frame", show=False),
        Binding("end", "jump(-1)", "last frame", show=False),
        Binding("p", "label(True)", "positive", tooltip="label this frame (or the range) positive"),
        Binding("n", "label(False)", "negative", tooltip="label this frame (or the range) negative"),
        Binding("x,delete", "unlabel", "clear this frame's label", show=False),
        Binding("space", "toggle_range", "range", tooltip="start a range: the next p or n labels all of it"),
        Binding("escape", "cancel_range", "cancel the range", show=False),
        Binding("u", "undo", "undo", tooltip="undo the last labelling (any number of times)"),
        Binding("g", "pick_goal", "goal", tooltip="pick or create the goal to label"),
        Binding("s", "suggested", "suggest", tooltip="jump to the next frame active labelling suggests"),
        Binding("pagedown,greater_than_sign", "episode(1)", "next episode", show=False),
        Binding("pageup,less_than_sign", "episode(-1)", "previous episode", show=False),
        Binding("q", "back", "back", tooltip="back to the episodes"),
    ]
    HELP_TITLE = "Label screen"
    HELP_NOTES = (
        "Labels are saved the moment a key is pressed. A range (space) labels every frame from "
        "where it started to here with the next p or n. s jumps to the frame active labelling "
        "suggests: where the goal's discriminator is least sure. p(goal) is that discriminator's "
        "probability at this frame; the timeline's third line shows it along the episode."
    )

    def __init__(self, episode: int, goal: str | None, step: int = 0) -> None:
        super().__init__()
        self.episode_id = episode
        self.goal_name = goal
        self.step = step
        self.labels: dict[int, bool] = {}
        self.undo_stack: list[tuple[str, int, Change]] = []
        self.range_start: int | None = None
        self.info: EpisodeInfo | None = None
        self.probs: list[float] | None = None
        self._probs_for: tuple[str, int, int | None] | None = None
        """(goal, episode, discriminator id) of the probabilities shown."""
        self._seen: tuple[int, int, int, int, float] | None = (
            None  # the labels on screen, to notice other writers
        )
        self._painted = False  # whether the screen has been painted once (`_first_painted`)
        self.unreadable: dict[int, str] = {}
        """Episodes whose file cannot be read, and why: no frame of theirs is shown or labelled."""
        self.suggestions: list[tuple[int, int]] = []
        self.following: tuple[int, int] | None = None
        """The suggested frame `s` went to: labelling it goes on to the next suggestion."""
        self._last_key = time.monotonic()
        self._seconds = 0.0
        self._keys = 0

    def compose(self) -> ComposeResult:
        image_cls = self.image_cls
        yield Static(id="label-title")
        yield FrameView(image_cls, id="main-frame")
        yield Filmstrip(image_cls, id="filmstrip")
        yield Timeline(id="timeline")
        yield StatusLine(id="label-status")
        yield Footer()

    def on_resize(self) -> None:
        # Small terminals give the space to the main frame; the strip shrinks first.
        self.query_one(Filmstrip).styles.height = max(3, min(8, self.size.height // 5 - 1))

    _probabilities: GoalProbabilities
    """p(goal) along the episode, computed out of this process."""

    def on_mount(self) -> None:
        self._probabilities = GoalProbabilities(self.ws)
        self.set_interval(1.5, self.notice_outside_labels)
        self.show_place()

    def show_place(self) -> None:
        """The episode, goal and step given (`__init__`, `reopen`) on screen."""
        try:
            self.load_episode(self.episode_id, self.step)
        except PrimerError as exc:  # its row changed since the list was read: said, and back
            self.tell_once([str(exc)])
            # Back to the episodes (always beneath), once this screen is in place: popping it
            # while it is still being pushed leaves the push waiting for ever.
            self.set_timer(0.05, self._leave_unreadable)
            return
        self.call_after_refresh(self._first_painted)
        if self.goal_name is None:
            self.action_pick_goal()

    def reopen(self, episode: int, goal: str | None, step: int = 0) -> None:
        """Opened again from the episodes: this screen is kept (`tui.app.KEPT`), and shows the new
        place once it is back on top (`on_screen_resume`). Its undo stack is kept too. The place
        is taken now, before the screen is pushed: a key typed right after the one that opened
        it reaches the screen before its resume does, and must act on the new place, never on
        the frame it showed last time."""
        self._reopened = True
        self._take_place(episode, goal, step)
        try:
            self.load_episode(episode, step)
        except PrimerError:  # gone meanwhile: nothing is labelled there, and it is said when shown
            self.info = None

    def _take_place(self, episode: int, goal: str | None, step: int) -> None:
        self.goal_name = goal
        self.suggestions, self.following = [], None
        self._last_key = time.monotonic()  # the time away is not labelling time
        self.episode_id, self.step, self._painted = episode, step, False

    _reopened = False
    """Opened again and not yet back on top: its resume shows the new place."""

    def on_screen_resume(self) -> None:
        if not self._reopened:  # back from a dialog or the help: as it was
            return
        self._reopened = False  # its place was taken when it was reopened (keys since moved it)
        self.show_place()

    def on_screen_suspend(self) -> None:
        self.flush_effort()  # the screen may stay in the app for hours: its effort is logged now

    def _first_painted(self) -> None:
        """The workers that render frames and compute probabilities start now: started with
        the screen, they held the interpreter while it was laid out and painted (the picture
        came 150-500 ms later, measured), and the views' sizes are known only now."""
        self._painted = True
        self.load_probs()
        self.show_frames()

    # -- state ---------------------------------------------------------------------

    def goal(self) -> Goal | None:
        if not self.goal_name:
            return None
        try:
            return get_goal(self.ws, self.goal_name)
        except PrimerError:
            if self.ws.query("SELECT 1 FROM goals WHERE name = ?", (self.goal_name,)):
                raise  # there, but its row cannot be read: said by the caller
            self._goal_gone(self.goal_name)
            return None

    def _goal_gone(self, name: str) -> None:
        """The goal was removed by another program: the screen lets go of it, its labels and
        counts with it, and says so once (every part of the screen that asks no longer does)."""
        self.goal_name = None
        if self.primer.goal == name:
            self.primer.goal = None
        self.labels, self._goal_counts, self.probs, self._probs_for = {}, None, None, None
        self._seen = None
        with contextlib.suppress(NoMatches):
            self.query_one(Timeline).set_labels({})
            self.query_one(Timeline).set_probs(None, NO_DISCRIMINATOR)
        self.notify(
            f"the goal {quoted(name, 80)} was removed by another program: press g to pick or make one",
            severity="warning",
            markup=False,
        )

    def load_episode(self, episode: int, step: int = 0) -> None:
        self.info = get_episode(self.ws, episode)
        self.unreadable.pop(episode, None)  # its file may be back: read again, said again only if not
        self.episode_id = episode
        self.step = max(0, min(step, self.info.length))
        self.range_start = None
        self.query_one(Timeline).length = self.info.length
        self.reload_labels()

    def notice_outside_labels(self) -> None:
        """Labels written by another process (`primer label-auto` in another shell) show up here;
        whether there are any is read in a worker, not on the UI thread."""
        if self.goal_name and self.info is not None and self.is_current:
            goal, episode, seen = self.goal_name, self.episode_id, self._seen
            self.read_in_worker(
                lambda: (goal, episode, seen != labels_fingerprint(self.ws, goal, episode)),
                self._outside_labels_seen,
                group="outside-labels",
                quiet=True,  # the next key press or check says what is wrong
            )

    def _outside_labels_seen(self, read: tuple[str, int, bool]) -> None:
        goal, episode, changed = read
        if changed and (self.goal_name, self.episode_id) == (goal, episode):  # still the same ones
            with contextlib.suppress(PrimerError):  # a row that cannot be read: the next key says it
                if self.goal() is None:
                    self.refresh_view()
                    return
            self.reload_labels()

    def reload_labels(self) -> None:
        self._seen = labels_fingerprint(self.ws, self.goal_name, self.episode_id) if self.goal_name else None
        if self.goal_name:
            damaged: list[str] = []  # a label row of the wrong type is left out, and said once
            self.labels = {
                lab.step: lab.positive
                for lab in list_labels(self.ws, self.goal_name, self.episode_id, damaged)
            }
            self.tell_once(damaged)
        else:
            self.labels = {}
        self._goal_counts = None
        self.query_one(Timeline).set_labels(self.labels)
        self.load_probs()
        self.refresh_view()

    def load_probs(self) -> None:
        """The goal's latest discriminator on this episode, computed in a worker thread that asks
        the probability worker process (`core.feedback.prob_worker`): torch is slow to import and
        never in this process; the model is loaded once per version, and the probabilities
        once per version and episode."""
        key = (self.goal_name, self.episode_id)
        if self._probs_for is not None and self._probs_for[:2] != key:
            self._show_probs(None, None)  # another episode or goal: the old row is not its
        if self.goal_name:
            if self._probs_for is None or self._probs_for[:2] != key:
                with contextlib.suppress(NoMatches):
                    self.query_one(Timeline).set_probs(None, COMPUTING)
            if self._painted:
                self.compute_probs(self.goal_name, self.episode_id)

    @work(thread=True, exclusive=True, group="probs")
    def compute_probs(self, goal: str, episode: int) -> None:
        try:
            latest = latest_discriminator(self.ws, goal)
        except PrimerError:
            latest = None
        if latest is None:
            self.app.call_from_thread(self._show_probs, None, (goal, episode, None))
            return
        disc_id, version = latest
        if self._probs_for == (goal, episode, disc_id):
            return
        try:
            ro = self.frames.rollout(episode)
        except PrimerError as exc:  # said once, with the frames' own failure
            self.app.call_from_thread(self._show_probs, None, (goal, episode, None), UNREADABLE)
            self.app.call_from_thread(self._episode_unreadable, episode, str(exc))
            return
        try:  # a damaged discriminator: said in a toast, the screen goes on
            p = self._probabilities.probs(goal, version, ro.observations, ro.actions)
        except PrimerError as exc:
            self.app.call_from_thread(self._show_probs, None, (goal, episode, None), UNREADABLE)
            self.app.call_from_thread(
                self.notify, shown(str(exc), 400), severity="error", timeout=10, markup=False
            )
            return
        self.app.call_from_thread(self._show_probs, [float(v) for v in p], (goal, episode, disc_id))

    def _show_probs(
        self, probs: list[float] | None, key: tuple[str, int, int | None] | None, note: str = NO_DISCRIMINATOR
    ) -> None:
        if key is not None and key[:2] != (self.goal_name, self.episode_id):
            return  # computed for an episode or goal left meanwhile
        self.probs, self._probs_for = probs, key
        with contextlib.suppress(NoMatches):  # the screen was closed meanwhile
            self.query_one(Timeline).set_probs(probs, note)
            self.query_one("#label-status", StatusLine).show(self._status())

    def refresh_view(self) -> None:
        assert self.info is not None
        timeline = self.query_one(Timeline)
        timeline.cursor = self.step
        timeline.range_start = self.range_start
        self.query_one("#label-title", Static).update(self._title(), layout=False)
        self.query_one("#label-status", StatusLine).show(self._status())
        self.show_frames()

    def _title(self) -> str:
        assert self.info is not None
        goal = self.goal()
        g = f"[b]{lit(goal.name)}[/b] ({lit(goal.features)})" if goal else "[i]no goal: press g[/i]"
        # Where you are first: a narrow terminal cuts the end of the line, not the step.
        return (
            f" step {self.step}/{self.info.length}  ·  {g}  ·  episode {self.info.id}, seed {self.info.seed},"
            f" return {number_text(self.info.ret)}  ·  "
            f"{lit(self.info.source, 40)}/{lit(self.info.policy, 60)}"
        )

    def _counts(self) -> dict[str, int]:
        # Counted once per labelling change, not on every key: the status line repaints per key.
        if self._goal_counts is None:
            self._goal_counts = label_counts(self.ws, self.goal_name) if self.goal_name else {}
        return self._goal_counts

    _goal_counts: dict[str, int] | None = None

    def _status(self) -> str:
        # What this frame is first; the line wraps rather than cut what follows.
        here = self.labels.get(self.step)
        mark = "[#3fb950]positive[/]" if here else "[#f85149]negative[/]" if here is False else "unlabelled"
        parts = []
        if self.range_start is not None:
            lo, hi = sorted((self.range_start, self.step))
            parts.append(f"[b]range {lo}..{hi}[/b] ({hi - lo + 1} frames): p/n to label, esc to cancel")
        parts.append(f"this frame: {mark}")
        if self.probs is not None and self.step < len(self.probs):
            parts.append(f"p(goal) {self.probs[self.step]:.2f}")
        if self.goal_name:
            c = self._counts()
            ep_pos = sum(self.labels.values())
            parts.append(f"goal +{c['positive']} −{c['negative']}")
            parts.append(f"this episode +{ep_pos} −{len(self.labels) - ep_pos}")
        parts.append("? all keys")
        return " " + "  ·  ".join(parts)

    # -- frames --------------------------------------------------------------------

    def show_frames(self) -> None:
        """Put cached frames on screen now; render the missing ones in a worker."""
        try:
            self._show_frames()
        except NoMatches:
            # Frames rendered in a worker can arrive while the screen is being taken down (a
            # quick `q`): its views have lost their parts, and there is nothing to show them in.
            return

    def _show_frames(self) -> None:
        assert self.info is not None
        if self.episode_id in self.unreadable:  # said once; nothing to render again on every key
            self._show_unreadable()
            return
        missing_main: list[int] = []
        missing_thumbs: list[int] = []
        main = self.query_one("#main-frame", FrameView)
        img = self.frames.cached(self.episode_id, self.step, MAIN_SIZE)
        main.show(img)
        if img is None:
            missing_main.append(self.step)
        strip = self.query_one(Filmstrip)
        for view, offset in zip(strip.views(), strip.offsets(), strict=True):
            s = self.step + offset
            if not 0 <= s <= self.info.length:
                view.show(None, "")
                view.query_one(".frame-placeholder", Static).update("", layout=False)
                continue
            thumb = self.frames.cached(self.episode_id, s, THUMB_SIZE)
            view.show(thumb, self._thumb_caption(s))
            if thumb is None:
                view.query_one(".frame-placeholder", Static).update("…", layout=False)
                missing_thumbs.append(s)
        if not self._painted:  # the workers start once the screen is on it (`_first_painted`)
            return
        fits = (self._fit(main), self._fit(strip.views()[0]))
        self.render_frames(self.episode_id, self.step, self.info.length, missing_main, missing_thumbs, fits)

    @staticmethod
    def _fit(view: FrameView) -> tuple[int, int] | None:
        """The cell size a half-block picture takes in `view`, for warming its rows."""
        widget = view.query_one(".frame-image")
        fitted = getattr(widget, "fitted", None)
        if fitted is None or not widget.size.area:
            return None
        w, h = fitted(*widget.size)
        return (w, h) if w and h else None

    def _thumb_caption(self, step: int) -> str:
        lab = self.labels.get(step)
        mark = "[#3fb950]+[/]" if lab else "[#f85149]−[/]" if lab is False else "·"
        return f"{step} {mark}"

    def _warm(self, episode: int, steps: list[int], fits: tuple[tuple[int, int] | None, ...]) -> None:
        """Render `steps` into the cache and pre-build their half-block rows."""
        main_fit, thumb_fit = fits
        self.frames.prefetch(episode, steps, MAIN_SIZE)
        self.frames.prefetch(episode, steps, THUMB_SIZE)
        for s in steps:
            if main_fit:
                halfcell_lines(self.frames.frame(episode, s, MAIN_SIZE), *main_fit)
            if thumb_fit:
                halfcell_lines(self.frames.frame(episode, s, THUMB_SIZE), *thumb_fit)

    @work(thread=True, exclusive=True, group="frames")
    def render_frames(
        self,
        episode: int,
        step: int,
        length: int,
        main: list[int],
        thumbs: list[int],
        fits: tuple[tuple[int, int] | None, ...],
    ) -> None:
        try:
            self._render_frames(episode, step, length, main, thumbs, fits)
        except PrimerError as exc:  # a damaged episode file: say so, keep the app running
            self.app.call_from_thread(self._episode_unreadable, episode, str(exc))

    def _episode_unreadable(self, episode: int, why: str) -> None:
        if episode in self.unreadable:  # a second render that started before the first failed
            return
        self.unreadable[episode] = why
        self.tell_once([why])  # once in the app: the episodes screen may have said it
        if episode == self.episode_id and self.is_mounted:
            self.show_frames()

    def _readable_again(self) -> bool:
        """Whether the unreadable episode shown reads now (its file put back): then it is no
        longer held as unreadable, and the screen renders it again."""
        try:
            self.frames.rollout(self.episode_id)
        except PrimerError:
            return False
        self.unreadable.pop(self.episode_id, None)
        return True

    def _show_unreadable(self) -> None:
        main = self.query_one("#main-frame", FrameView)
        main.show(None, "")
        main.query_one(".frame-placeholder", Static).update(
            f"episode {self.episode_id} cannot be read: its frames are not shown, nor labelled", layout=False
        )
        for view in self.query_one(Filmstrip).views():
            view.show(None, "")
            view.query_one(".frame-placeholder", Static).update("", layout=False)

    def _render_frames(
        self,
        episode: int,
        step: int,
        length: int,
        main: list[int],
        thumbs: list[int],
        fits: tuple[tuple[int, int] | None, ...],
    ) -> None:
        worker = get_current_worker()
        if main or thumbs:
            self.frames.prefetch(episode, main, MAIN_SIZE)
            self.frames.prefetch(episode, thumbs, THUMB_SIZE)
            if not worker.is_cancelled:
                self.app.call_from_thread(self._frames_ready, episode)
        # Fill the cache around the cursor, nearest first, in small chunks so that a
        # newer request (which cancels this worker) is served without waiting long.
        ahead = list(range(step + 1, min(length, step + PREFETCH_AHEAD) + 1))
        behind = list(range(max(0, step - PREFETCH_BEHIND), step))
        for chunk in (ahead[:10], behind, ahead[10:]):
            for i in range(0, len(chunk), 10):
                if worker.is_cancelled:
                    return
                self._warm(episode, chunk[i : i + 10], fits)

    def _frames_ready(self, episode: int) -> None:
        if episode == self.episode_id and self.is_mounted:
            self.show_frames()

    # -- effort --------------------------------------------------------------------

    def on_key(self, event: Key) -> None:
        now = time.monotonic()
        self._seconds += min(now - self._last_key, IDLE_CAP_S)
        self._last_key = now
        self._keys += 1

    def flush_effort(self) -> None:
        if self._seconds or self._keys:
            # Bookkeeping: a workspace that refuses the write (read-only, full) has said so already.
            with contextlib.suppress(PrimerError):
                log_effort(self.ws, SECONDS, self._seconds, context="label")
                log_effort(self.ws, KEYSTROKES, self._keys, context="label")
            self._seconds, self._keys = 0.0, 0

    def on_unmount(self) -> None:
        self.flush_effort()
        self._probabilities.close()

    # -- actions -------------------------------------------------------------------

    def action_move(self, delta: int) -> None:
        assert self.info is not None
        self.step = max(0, min(self.info.length, self.step + delta))
        self.refresh_view()

    def action_jump(self, step: int) -> None:
        assert self.info is not None
        self.step = self.info.length if step < 0 else min(step, self.info.length)
        self.refresh_view()

    def action_toggle_range(self) -> None:
        self.range_start = None if self.range_start is not None else self.step
        self.refresh_view()

    def action_cancel_range(self) -> None:
        self.range_start = None
        self.refresh_view()

    def _apply(self, positive: bool | None) -> None:
        goal = self.goal()
        if self.info is None or self.info.id != self.episode_id:
            self.notify(f"episode {self.episode_id} is not shown: nothing is labelled", severity="warning")
            return
        if goal is None:
            self.notify("pick a goal first (g)", severity="warning")
            return
        if self.episode_id in self.unreadable and self._readable_again():
            self.show_frames()
            self.load_probs()
        if self.episode_id in self.unreadable:  # a label of a frame nobody saw trains nothing
            self.notify(
                f"episode {self.episode_id} cannot be read, so nothing there is labelled:"
                f" {shown(self.unreadable[self.episode_id], 300)}",
                severity="warning",
                markup=False,
            )
            return
        lo, hi = (self.step, self.step) if self.range_start is None else sorted((self.range_start, self.step))
        allowed = labelable_steps(goal, self.info.length)
        steps = [s for s in range(lo, hi + 1) if s in allowed]
        if not steps:
            self.notify(
                f"the last frame has no action, so {goal.name!r} cannot label it",
                severity="warning",
            )
            return
        try:
            change = set_labels(self.ws, goal.name, self.episode_id, steps, positive, uid=self.info.uid)
        except PrimerError as exc:
            self.notify(str(exc), severity="error")
            return
        self.undo_stack.append((goal.name, self.episode_id, change))
        for s in steps:
            if positive is None:
                self.labels.pop(s, None)
            else:
                self.labels[s] = positive
        self.range_start = None
        self._goal_counts = None
        self.query_one(Timeline).set_labels(self.labels)
        self._seen = labels_fingerprint(self.ws, goal.name, self.episode_id)
        self.flush_effort()
        self.refresh_view()

    def action_label(self, positive: bool) -> None:
        here = (self.episode_id, self.step)
        single = self.range_start is None
        self._apply(positive)
        # A frame reached with `s` is one of the suggestions: labelling it goes on to the next,
        # so following the suggestions is one key a frame.
        if single and self.following == here and here[1] in self.labels:
            self.action_suggested()

    def action_unlabel(self) -> None:
        self._apply(None)

    def action_undo(self) -> None:
        if not self.undo_stack:
            self.notify("nothing to undo")
            return
        goal, episode, change = self.undo_stack.pop()
        try:
            restored = restore_labels(self.ws, goal, episode, change)
        except PrimerError as exc:  # the goal removed meanwhile, a busy or read-only workspace
            self.undo_stack.append((goal, episode, change))
            self.notify(str(exc), severity="error")
            return
        if goal != self.goal_name:
            self.goal_name = goal
        first = min(restored or change.before)
        if episode != self.episode_id:
            self.load_episode(episode, first)
        else:
            self.step = first
        self.reload_labels()
        kept = len(change.before) - len(restored)
        left = f"; {kept} frame{'s' if kept != 1 else ''} labelled since by another program left as they are"
        said = undo_summary(restored) if restored else "nothing"
        self.notify(f"undone: {said} ({goal!r}, episode {episode}){left if kept else ''}")

    def action_suggested(self) -> None:
        """Jump to the next frame active labelling suggests (computed in a worker)."""
        if not self.goal_name:
            self.notify("pick a goal first (g)", severity="warning")
            return
        while self.suggestions:
            episode, step = self.suggestions.pop(0)
            if episode == self.episode_id and step in self.labels:
                continue
            if episode != self.episode_id:
                self.load_episode(episode, step)
            else:
                self.step = step
                self.refresh_view()
            self.following = (episode, step)
            self.notify(
                f"suggested: episode {episode} step {step} ({len(self.suggestions)} more;"
                " p/n labels it and goes on)",
                timeout=2,
            )
            return
        self.notify("finding the frames that would teach the discriminator most…", timeout=2)
        self._asked_at = (self.goal_name, self.episode_id, self.step)
        self.find_suggestions(self.goal_name)

    @work(thread=True, exclusive=True, group="suggest")
    def find_suggestions(self, goal: str) -> None:
        from core.feedback.suggest import spread_at_random, suggest

        try:
            found = suggest(self.ws, goal, 20)
        except PrimerError as exc:
            self.app.call_from_thread(self.notify, str(exc), severity="warning")
            return
        if note := spread_at_random(goal, found):  # not the frames that would teach most: said
            self.app.call_from_thread(self.notify, note, timeout=6)
        self.app.call_from_thread(self._suggested, [(s.episode, s.step) for s in found])

    _asked_at: tuple[str, int, int] | None = None

    def _suggested(self, picks: list[tuple[int, int]]) -> None:
        # A result that arrives after the person moved on (another frame, episode or goal, or a
        # dialog open) must not move them: it waits for the next `s`.
        asked, self._asked_at = self._asked_at, None
        if asked is None or asked[0] != self.goal_name:
            return
        self.suggestions = picks
        if not picks:
            self.notify("no unlabelled frames to suggest")
        elif self.app.screen is not self or asked[1:] != (self.episode_id, self.step):
            self.notify(f"{len(picks)} suggested frames ready: press s to go to the first", timeout=4)
        else:
            self.action_suggested()

    def action_pick_goal(self) -> None:
        from tui.screens.goal_picker import GoalPicker

        def picked(name: str | None) -> None:
            if name:
                self.goal_name = name
                self.primer.goal = name
                self.reload_labels()

        self.app.push_screen(GoalPicker(self.ws, self.goal_name), picked)

    def action_episode(self, delta: int) -> None:
        damaged: list[str] = []  # a damaged row is said once and stepped over, not a wall
        ids = [e.id for e in list_episodes(self.ws, damaged)]
        self.tell_once(damaged)
        i = ids.index(self.episode_id) if self.episode_id in ids else 0
        j = max(0, min(len(ids) - 1, i + delta))
        if ids[j] != self.episode_id:
            self.load_episode(ids[j], 0)

    def _leave_unreadable(self) -> None:
        if self.app.screen is self:
            self.app.pop_screen()

    def action_back(self) -> None:
        if len(self.app.screen_stack) > 2:
            self.app.pop_screen()
        else:
            self.app.exit()
