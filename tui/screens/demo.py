"""The demonstration screen: the current frame and one looping preview per menu item.

Previews are computed in worker processes (`core.feedback.preview_worker`), waited on
in a thread worker, so keys are handled while they run; the status line says
what is being computed. `1`-`9` choose, `r` resamples, `e` ends the episode
here (saved, and `n` starts another), `q` leaves (what was chosen is kept).
"""

import time

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Grid, Horizontal
from textual.widgets import Footer, Static

from core.common.errors import PrimerError
from core.common.text import shown
from core.envs.kits import EnvKit, kit_for
from core.feedback.demonstration import DemoSession
from core.feedback.previews import Previewer, PreviewRunner, parse_menu
from core.store.comparisons import Segment
from core.store.demonstrations import MenuItem
from core.store.labels import PERSON
from core.store.option_ends import GoalEnd
from tui.markup import lit
from tui.pictures import HOLD_TICKS, PREVIEW_FPS, Clip, thumb_width
from tui.screens.base import PrimerScreen
from tui.widgets.frame_view import FrameView

CHOOSE = Binding.Group("choose", compact=True)
"""The footer shows the digits of the menu's items as one key group: `12 choose`."""


class DemoScreen(PrimerScreen[None]):
    """Demonstrate a task by choosing, every `segment` steps, which menu item runs next."""

    BINDINGS = [
        *[
            Binding(str(k), f"choose({k - 1})", f"choose {k}", group=CHOOSE, tooltip="choose that preview")
            for k in range(1, 10)
        ],
        Binding("r", "resample", "resample", tooltip="sample every preview again"),
        Binding("e", "end", "end episode", tooltip="end the episode here (it is saved)"),
        Binding("n", "new", "new demo", tooltip="start the next demonstration"),
        Binding("q,escape", "back", "leave", tooltip="leave (what was chosen is kept)"),
    ]
    HELP_TITLE = "Demonstration"
    HELP_NOTES = (
        "Each preview is what its menu item would do over the next N steps from the exact current "
        "state, with its return so far; a primitive that ends at its goal runs until its goal "
        "holds or its cap ('goal in 12': it reached it in 12 steps; '200, no goal': its cap). Choosing one "
        "appends its steps and stores 'chosen beats rejected' for each other preview; choices and "
        "seconds count as human effort. A choice waits for the next state's previews: keys pressed "
        "before they are shown are refused, and said, not kept for later."
    )

    def __init__(
        self, primitives: list[str], segment: int = 20, seed: int | None = None, ends: GoalEnd | None = None
    ) -> None:
        super().__init__()
        self.labels = primitives
        self.ends = ends
        """The rule every goal primitive on the menu ends by (None: each its own, or fixed)."""
        self.segment = segment
        self.first_seed = seed
        self.menu: list[MenuItem] = []
        self.previewer: Previewer | None = None
        self.session: DemoSession | None = None
        self.previews: list[Segment] = []
        self._told_not_shown = False  # that a key came before the previews (said once a wait)
        self.busy = "starting preview workers…"
        self.tick = 0
        self.started = time.monotonic()
        self.ended: float | None = None  # the clock stops when the episode ends
        self.demos_done = 0
        self._images: dict[int, Clip] = {}
        self.views: list[FrameView] = []  # the previews' boxes, looked up once, not on every tick
        self.kit: EnvKit = kit_for("")

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "choose" and parameters and isinstance(parameters[0], int):
            return parameters[0] < len(self.menu)  # keys past the menu are not offered
        return True

    def compose(self) -> ComposeResult:
        yield Static(id="demo-title")
        with Horizontal(id="demo-body"):
            yield FrameView(self.image_cls, "current state", id="demo-current")
            yield Grid(id="demo-previews")
        yield Static(id="demo-status")
        yield Footer()

    def on_mount(self) -> None:
        self.kit = kit_for(self.ws.env_id)
        try:
            self.menu = parse_menu(self.ws, self.labels, self.ends)
        except PrimerError as exc:
            self.notify(str(exc), severity="error")
            self.app.pop_screen()
            return
        self.refresh_bindings()  # the footer shows as many digits as the menu has items
        grid = self.query_one("#demo-previews", Grid)
        grid.styles.grid_size_columns = 2 if len(self.menu) <= 4 else 3
        for i, item in enumerate(self.menu):
            view = FrameView(self.image_cls, f"[b]{i + 1}[/b] {lit(item.title)}", id=f"preview-{i}")
            self.views.append(view)
            grid.mount(view)
        self.set_interval(1 / PREVIEW_FPS, self.play_previews)
        self.set_interval(1.0, self.show_title)
        self.show_title()
        self.start_workers()

    # -- workers -------------------------------------------------------------------

    @work(thread=True, exclusive=True, group="demo")
    def start_workers(self) -> None:
        from core.feedback.preview_worker import PreviewPool

        try:
            previewer: Previewer = PreviewPool(self.ws.root, self.menu, workers=2)
        except PrimerError as exc:  # a primitive that cannot be loaded: said, and the screen closes
            self.app.call_from_thread(self._cannot_start, exc)
            return
        except Exception as exc:  # no processes here: compute previews in this process instead
            self.app.call_from_thread(self.notify, f"previews in-process ({exc})", severity="warning")
            try:
                previewer = PreviewRunner(self.ws, self.menu)
            except PrimerError as err:
                self.app.call_from_thread(self._cannot_start, err)
                return
        self.app.call_from_thread(self._workers_ready, previewer)

    def _cannot_start(self, exc: PrimerError) -> None:
        self.notify(str(exc), severity="error", timeout=10)
        if self.is_attached and self.app.screen is self:
            self.app.pop_screen()

    def _workers_ready(self, previewer: Previewer) -> None:
        if not self.is_attached:
            previewer.close()
            return
        self.previewer = previewer
        try:
            self.new_session()
        except PrimerError as exc:  # the workspace refused the new demonstration (full, read-only)
            self._cannot_start(exc)

    def new_session(self) -> None:
        assert self.previewer is not None
        seed = None if self.first_seed is None else self.first_seed + self.demos_done
        self.session = DemoSession(
            self.ws, self.menu, self.segment, seed=seed, who=PERSON, previewer=self.previewer
        )
        self.started = time.monotonic()
        self.ended = None
        self.previews = []
        self.compute(resample=False)

    def compute(self, resample: bool) -> None:
        self.busy = "resampling previews…" if resample else "computing previews…"
        self.previews = []
        self.show_status()
        self.run_previews(resample)

    @work(thread=True, exclusive=True, group="demo")
    def run_previews(self, resample: bool) -> None:
        session = self.session
        assert session is not None
        width = thumb_width(self.image_cls)
        t0 = time.perf_counter()
        try:
            segs = session.resample(width) if resample else session.previews(width)
        except (PrimerError, EOFError, OSError) as exc:  # OSError/EOF: the screen closed the workers
            if self.is_attached:
                said = str(exc) if isinstance(exc, PrimerError) else f"the preview workers ended ({exc})"
                self.app.call_from_thread(self._previews_failed, said, isinstance(exc, PrimerError))
            return
        images = {i: Clip(s.frames) for i, s in enumerate(segs) if s.frames is not None}
        ms = (time.perf_counter() - t0) * 1000
        self.app.call_from_thread(self._previews_ready, session, segs, images, ms)

    def _previews_failed(self, said: str, again: bool) -> None:
        """No previews this time: said, and the status no longer claims they are coming."""
        self.busy = ""
        self.notify(shown(said, 400), severity="error", markup=False)
        self.show_status(
            "no previews: r tries again" if again else "no previews: leave with q and open it again"
        )

    def _previews_ready(
        self, session: DemoSession, segs: list[Segment], images: dict[int, Clip], ms: float
    ) -> None:
        if session is not self.session or session.done:
            return  # a newer demonstration, or this one ended while its previews were computed
        self.previews, self._images = segs, images
        self._told_not_shown = False
        self.busy = ""
        self.tick = 0
        session.shown_at = time.monotonic()  # a choice's time counts from when the previews are seen
        for i, seg in enumerate(segs):
            self.views[i].caption = self._caption(i, seg)
        if 0 in images:
            self.query_one("#demo-current", FrameView).show(images[0][0], self._current_caption())
        self.show_status(f"previews in {ms:.0f} ms")

    # -- display -------------------------------------------------------------------

    def _caption(self, i: int, seg: Segment) -> str:
        # The numbers first, the name last: a narrow window cuts a caption's end, and the item's
        # number names it already (at 80x24 `3 repeat:1 (left) ·` lost its return). An option's
        # run: its steps, and whether it reached its goal.
        run = ""
        if seg.at_goal is not None:
            n = len(seg.actions)
            run = f" · [green]goal in {n}[/green]" if seg.at_goal else f" · [yellow]{n}, no goal[/yellow]"
        end = ""
        if seg.ended:
            end = f" · [green]{lit(self.kit.success_past)}[/green]" if seg.success else " · [red]ends[/red]"
        return f"[b]{i + 1}[/b] {seg.ret:+.1f}{run}{end} · {lit(self.menu[i].title)}"

    def _current_caption(self) -> str:
        s = self.session
        return f"step {s.step}" if s else ""

    def play_previews(self) -> None:
        if not self._images:
            return
        self.tick += 1
        for i, frames in self._images.items():
            k = self.tick % (len(frames) + HOLD_TICKS)
            self.views[i].show(frames[min(k, len(frames) - 1)])

    def show_title(self) -> None:
        s = self.session
        if s is None:
            text = " [b]Demonstration[/b] · starting…"
        else:
            elapsed = (self.ended or time.monotonic()) - self.started
            text = (
                f" [b]Demo {s.id}[/b] · decision {s.decision + 1} · step {s.step}"
                f" · return {s.ret:+.1f} · {int(elapsed) // 60:02d}:{int(elapsed) % 60:02d}"
                f" · N {self.segment} · seed {s.seed}"
            )
        self.query_one("#demo-title", Static).update(text)

    def show_status(self, note: str = "") -> None:
        s = self.session
        if self.busy:
            text = f" [yellow]⏳ {self.busy}[/yellow]"
        elif s is not None and s.done:
            how = f"[green]{lit(self.kit.success_past)}[/green]" if s.success else "ended"
            text = (
                f" episode {how} · return {s.ret:+.1f} · {s.decision} choices saved"
                " · n: new demonstration · q: leave"
            )
        else:
            # What just happened first: a narrow terminal cuts the end, and the keys are in the footer too.
            one = "[yellow]one item: choices make no comparisons[/yellow] · " if len(self.menu) == 1 else ""
            first = f"{note} · " if note else ""
            text = f" {first}{one}choose 1-{len(self.menu)} · r resample · e end here · q leave"
        self.query_one("#demo-status", Static).update(text)

    # -- actions -------------------------------------------------------------------

    def action_choose(self, option: int) -> None:
        s = self.session
        if s is not None and s.done:
            return
        if option >= len(self.menu):  # a digit past the menu: said, so it is not taken as chosen
            self.notify(
                f"{option + 1} is not on the menu: choose 1-{len(self.menu)}", severity="warning", timeout=3
            )
            return
        if s is None or not self.previews:
            self._not_shown_yet("choose")
            return
        chosen = s.choose(option)
        last = self._images.get(option)
        self._images = {}
        if last:
            self.query_one("#demo-current", FrameView).show(last[-1], self._current_caption())
        self.show_title()
        if s.done:
            self.ended = time.monotonic()
            self.previews = []
            self.demos_done += 1
            self.show_status()
            self.notify(
                f"demonstration {s.id} ended: return {s.ret:+.1f}"
                + (f" · {self.kit.success_past}" if chosen.success else "")
            )
            return
        self.compute(resample=False)

    def action_resample(self) -> None:
        # One request at a time: the worker processes answer in order.
        if self.session is None or self.session.done:
            return
        if self.busy:
            self._not_shown_yet("resample")
            return
        # None shown and none coming: the last computation failed, and r tries it again.
        self.compute(resample=bool(self.previews))

    def _not_shown_yet(self, what: str) -> None:
        """A key that needs the previews, before they are shown: refused where it can be seen,
        not kept for previews the person has not seen. Said once a wait, not once a key (a
        flood of keys would pile up notes)."""
        if not self._told_not_shown:
            self._told_not_shown = True
            self.notify(f"the previews are not shown yet: {what} once they are", severity="warning")

    def action_end(self) -> None:
        s = self.session
        if s is None or s.done:
            return
        info = s.stop()
        self.ended = time.monotonic()
        self.show_title()
        self.previews, self._images = [], {}
        self.demos_done += 1
        self.busy = ""
        self.show_status()
        if info.choices:
            self.notify(f"demonstration {info.id} saved ({info.choices} choices)")
        else:
            self.notify("nothing was chosen, so nothing was saved")

    def action_new(self) -> None:
        if self.session is not None and self.session.done and self.previewer is not None:
            self.new_session()
        elif self.session is not None and not self.session.done:
            self.notify("this demonstration is still going: end it with e first, then n", severity="warning")

    def action_back(self) -> None:
        self.close_session()
        self.app.pop_screen()

    def close_session(self) -> None:
        if self.session is not None and not self.session.done:
            try:
                self.session.stop()
            except PrimerError as exc:  # its row removed meanwhile: said, and the screen still closes
                self.session.done = True
                self.notify(shown(str(exc), 400), severity="error", timeout=10, markup=False)
        if self.previewer is not None:
            self.previewer.close()
            self.previewer = None

    def on_unmount(self) -> None:
        self.close_session()
