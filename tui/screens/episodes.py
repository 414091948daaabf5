"""The episodes screen: every recorded episode, a strip of its frames, and a player.

Playback never waits on the UI thread: a worker renders the episode's frames
into the cache in order, and the player's timer shows the next frame once it is
there, so a slow render just slows the video down.
"""

from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.timer import Timer
from textual.widgets import DataTable, Footer, Static
from textual.worker import get_current_worker

from core.episodes import EpisodeInfo, list_episodes
from core.errors import PrimerError
from tui.screens.base import PrimerScreen
from tui.screens.label import MAIN_SIZE, THUMB_SIZE
from tui.widgets.frame_view import FrameView

SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)
BASE_FPS = 25.0
STRIP = 6


class EpisodesScreen(PrimerScreen[None]):
    """Browse episodes; enter opens the label screen at the player's frame."""

    BINDINGS = [
        Binding("space", "play", "play/pause"),
        Binding("plus,equals_sign", "speed(1)", "faster"),
        Binding("minus", "speed(-1)", "slower"),
        Binding("right", "seek(1)", "frame +1", show=False),
        Binding("left", "seek(-1)", "frame −1", show=False),
        Binding("r", "restart", "restart"),
        Binding("enter,l", "label", "label"),
        Binding("g", "pick_goal", "goal"),
        Binding("G", "goals", "goals & primitives"),
        Binding("J", "jobs", "jobs"),
        Binding("q", "quit_app", "quit"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.episodes: list[EpisodeInfo] = []
        self.current: EpisodeInfo | None = None
        self.play_step = 0
        self.playing = False
        self.speed_index = SPEEDS.index(1.0)
        self._timer: Timer | None = None

    def compose(self) -> ComposeResult:
        image_cls = self.image_cls
        yield Static(id="episodes-title")
        with Horizontal(id="episodes-body"):
            yield DataTable(id="episode-table", cursor_type="row", zebra_stripes=True)
            with Vertical(id="viewer"):
                yield FrameView(image_cls, id="player")
                with Horizontal(id="strip"):
                    for i in range(STRIP):
                        yield FrameView(image_cls, classes="thumb", id=f"strip-{i}")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one(DataTable)
        table.add_columns("id", "source", "len", "return", "seed")
        self.reload()
        table.focus()

    def on_screen_resume(self) -> None:
        self.reload()

    def reload(self) -> None:
        table = self.query_one(DataTable)
        keep = self.current.id if self.current else None
        self.episodes = list_episodes(self.ws)
        table.clear()
        for e in self.episodes:
            table.add_row(str(e.id), e.source, str(e.length), f"{e.ret:.1f}", str(e.seed), key=str(e.id))
        if keep is not None and any(e.id == keep for e in self.episodes):
            table.move_cursor(row=[e.id for e in self.episodes].index(keep))
        self._title()
        if not self.episodes:
            self.query_one("#player", FrameView).show(None, "no episodes yet: primer record --episodes 20")

    def _title(self) -> None:
        goal = self.primer.goal or "none (g to pick)"
        speed = SPEEDS[self.speed_index]
        state = "playing" if self.playing else "paused"
        self.query_one("#episodes-title", Static).update(
            f" [b]Primer[/b]  ·  {self.ws.env_id}  ·  {len(self.episodes)} episodes  ·  goal: {goal}"
            f"  ·  {state} at {speed:g}×"
        )

    @on(DataTable.RowHighlighted)
    def highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.row_key.value is None:
            return
        eid = int(event.row_key.value)
        self.current = next((e for e in self.episodes if e.id == eid), None)
        self.play_step = 0
        self.show_episode()

    @on(DataTable.RowSelected)
    def selected(self, event: DataTable.RowSelected) -> None:
        self.action_label()

    def strip_steps(self) -> list[int]:
        assert self.current is not None
        n = self.current.length
        return [round(i * n / (STRIP - 1)) for i in range(STRIP)]

    def show_episode(self) -> None:
        if self.current is None:
            return
        missing = False
        for i, s in enumerate(self.strip_steps()):
            img = self.frames.cached(self.current.id, s, THUMB_SIZE)
            self.query_one(f"#strip-{i}", FrameView).show(img, f"{s}")
            missing |= img is None
        missing |= not self.show_player_frame()
        if missing:
            self.render_episode(self.current.id, self.strip_steps(), self.current.length)

    def show_player_frame(self) -> bool:
        assert self.current is not None
        img = self.frames.cached(self.current.id, self.play_step, MAIN_SIZE)
        caption = f"episode {self.current.id}  ·  step {self.play_step}/{self.current.length}"
        self.query_one("#player", FrameView).show(img, caption)
        return img is not None

    @work(thread=True, exclusive=True, group="episode-frames")
    def render_episode(self, episode: int, strip: list[int], length: int) -> None:
        try:
            self._render_episode(episode, strip, length)
        except PrimerError as exc:  # a damaged episode file: say so, keep the app running
            self.app.call_from_thread(self.notify, str(exc), severity="error", timeout=10)

    def _render_episode(self, episode: int, strip: list[int], length: int) -> None:
        worker = get_current_worker()
        self.frames.prefetch(episode, strip, THUMB_SIZE)
        self.frames.prefetch(episode, [0], MAIN_SIZE)
        if not worker.is_cancelled:
            self.app.call_from_thread(self._ready, episode)
        for start in range(0, length + 1, 20):
            if worker.is_cancelled:
                return
            self.frames.prefetch(episode, range(start, min(length, start + 19) + 1), MAIN_SIZE)

    def _ready(self, episode: int) -> None:
        if self.current is not None and self.current.id == episode and self.is_mounted:
            self.show_episode()

    # -- player --------------------------------------------------------------------

    def _tick(self) -> None:
        if self.current is None or not self.playing:
            return
        if self.play_step >= self.current.length:
            self.action_play()
            return
        nxt = self.play_step + 1
        if self.frames.cached(self.current.id, nxt, MAIN_SIZE) is None:
            self.render_episode(self.current.id, self.strip_steps(), self.current.length)
            return  # wait for the renderer
        self.play_step = nxt
        self.show_player_frame()

    def action_play(self) -> None:
        if self.current is None:
            return
        if not self.playing and self.play_step >= self.current.length:
            self.play_step = 0
        self.playing = not self.playing
        self._restart_timer()
        self._title()

    def _restart_timer(self) -> None:
        if self._timer is not None:
            self._timer.stop()
            self._timer = None
        if self.playing:
            self._timer = self.set_interval(1.0 / (BASE_FPS * SPEEDS[self.speed_index]), self._tick)

    def action_speed(self, delta: int) -> None:
        self.speed_index = max(0, min(len(SPEEDS) - 1, self.speed_index + delta))
        self._restart_timer()
        self._title()

    def action_seek(self, delta: int) -> None:
        if self.current is None:
            return
        self.play_step = max(0, min(self.current.length, self.play_step + delta))
        if not self.show_player_frame():
            self.render_episode(self.current.id, self.strip_steps(), self.current.length)

    def action_restart(self) -> None:
        self.play_step = 0
        if self.current is not None:
            self.show_player_frame()

    def action_label(self) -> None:
        if self.current is None:
            return
        from tui.screens.label import LabelScreen

        self.playing = False
        self._restart_timer()
        self.app.push_screen(LabelScreen(self.current.id, self.primer.goal, self.play_step))

    def action_pick_goal(self) -> None:
        from tui.screens.goal_picker import GoalPicker

        def picked(name: str | None) -> None:
            if name:
                self.primer.goal = name
                self._title()

        self.app.push_screen(GoalPicker(self.ws, self.primer.goal), picked)

    def action_goals(self) -> None:
        from tui.screens.goals import GoalsScreen

        self.app.push_screen(GoalsScreen())

    def action_jobs(self) -> None:
        from tui.screens.jobs import JobsScreen

        self.app.push_screen(JobsScreen())

    def action_quit_app(self) -> None:
        self.app.exit()
