"""A primitive's evaluation: success (where the env's kit judges it) and return with their
intervals, and episodes to watch.

The numbers come from `core.learn.evaluation` on unseen seeds (the definitions of docs/method.md).
Those evaluation episodes are recorded (source `eval`) so they can be played back here and
browsed later; nothing labels or trains on them, since their seeds are the unseen ones.
"""

from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import Footer, OptionList, Static
from textual.widgets.option_list import Option
from textual.worker import get_current_worker

from core.common.errors import PrimerError
from core.common.seeds import EVAL_SEED_BASE
from core.common.text import number_text, shown
from core.learn.evaluation import EvalConfig, EvalReport, evaluate
from core.learn.over_policy import load_any_policy
from core.store.episodes import EpisodeInfo, list_episodes, record
from tui.markup import lit
from tui.screens.base import PrimerScreen
from tui.widgets.frame_view import FrameView

EPISODES = 20
PLAYBACK = EPISODES
"""Every evaluation episode can be played back (recorded once per primitive version's seeds)."""
SIZE = (480, 320)
FPS = 25.0


class EvaluationScreen(PrimerScreen[None]):
    BINDINGS = [
        Binding("space", "play", "play/pause"),
        Binding("r", "restart", "restart"),
        Binding("q,escape", "back", "back"),
    ]
    HELP_TITLE = "Evaluation"
    HELP_NOTES = (
        "Landing success and return with 95% intervals on seeds never used for training, with the "
        "most likely actions; a few evaluation episodes are played back."
    )

    def __init__(self, primitive: str, episodes: int = EPISODES) -> None:
        super().__init__()
        self.primitive, self.episodes = primitive, episodes
        self.recorded: list[EpisodeInfo] = []
        self.current: EpisodeInfo | None = None
        self.step = 0
        self.playing = True

    def compose(self) -> ComposeResult:
        yield Static(f" [b]Evaluation of {lit(self.primitive)}[/b]", id="eval-title")
        with Horizontal(id="eval-body"):
            with Vertical(id="eval-side"):
                yield Static(f" evaluating on {self.episodes} unseen seeds…", id="eval-report")
                yield OptionList(id="eval-episodes")
            yield FrameView(self.image_cls, "", id="eval-player")
        yield Footer()

    def on_mount(self) -> None:
        self.set_interval(1 / FPS, self.tick)
        self.run_eval()

    @work(thread=True, exclusive=True, group="evaluation")
    def run_eval(self) -> None:
        try:
            self.evaluate_and_record()
        except PrimerError as exc:
            self.app.call_from_thread(
                self.query_one("#eval-report", Static).update, f" [red]{lit(exc)}[/red]"
            )

    def evaluate_and_record(self) -> None:
        # A stored evaluation of this primitive version is shown, not run again, and the
        # episodes played back are recorded once per primitive.
        unkept: list[str] = []
        report = evaluate(
            self.ws, self.primitive, EvalConfig(episodes=self.episodes), reuse=True, unkept=unkept
        )
        self.app.call_from_thread(self.show_report, report)
        if unkept:
            self.app.call_from_thread(self.tell_once, unkept)
        seeds = range(EVAL_SEED_BASE, EVAL_SEED_BASE + PLAYBACK)
        kept = [
            e
            for e in list_episodes(self.ws)
            if e.source == "eval" and e.policy == self.primitive and e.seed in seeds
        ]
        eps = {e.seed: e for e in kept}
        if len(eps) < PLAYBACK:
            policy = load_any_policy(self.ws, self.primitive, deterministic=True)
            for e in record(self.ws, PLAYBACK, seed=EVAL_SEED_BASE, policy=policy, source="eval"):
                eps.setdefault(e.seed, e)
        self.app.call_from_thread(self.show_episodes, [eps[s] for s in seeds])

    def show_report(self, report: EvalReport) -> None:
        r = report.ret
        lines = [
            f" {report.episodes} unseen seeds from {report.seeds[0]:,}",
            f" return {number_text(r.mean)}  [{number_text(r.ci95[0])}, {number_text(r.ci95[1])}]",
            f" episode length {report.episode_length:.0f}",
        ]
        if (won := report.success) is not None:
            lines.insert(
                1,
                f" [b]{lit(won.title)} {won.rate:.0%}[/b]"
                f"  [{won.ci95[0]:.0%}, {won.ci95[1]:.0%}]  ({won.count} of {report.episodes})",
            )
        if (h := report.hold_rate) is not None:
            lines.append(f" hold {h.mean:.3f}  [{h.ci95[0]:.3f}, {h.ci95[1]:.3f}]")
        self.query_one("#eval-report", Static).update("\n".join(lines))

    def show_episodes(self, eps: list[EpisodeInfo]) -> None:
        self.recorded = eps
        ol = self.query_one(OptionList)
        text = [f"seed {e.seed:,} · return {number_text(e.ret, 0, True)} · {e.length} steps" for e in eps]
        ol.add_options([Option(t, id=str(e.id)) for t, e in zip(text, eps, strict=True)])
        ol.highlighted = 0
        ol.focus()
        self.play(eps[0])

    def on_option_list_option_highlighted(self, event: OptionList.OptionHighlighted) -> None:
        chosen = next((e for e in self.recorded if str(e.id) == event.option.id), None)
        if chosen is not None and chosen is not self.current:
            self.play(chosen)

    def play(self, ep: EpisodeInfo) -> None:
        self.current, self.step, self.playing = ep, 0, True
        self.render_frames(ep)

    @work(thread=True, exclusive=True, group="eval-frames")
    def render_frames(self, ep: EpisodeInfo) -> None:
        worker = get_current_worker()
        for start in range(0, ep.length + 1, 20):
            if worker.is_cancelled:
                return
            try:
                self.frames.prefetch(ep.id, range(start, min(ep.length, start + 19) + 1), SIZE)
            except PrimerError as exc:  # the episode's file removed or damaged meanwhile
                self.app.call_from_thread(self.notify, shown(str(exc), 400), severity="error", markup=False)
                return

    def tick(self) -> None:
        ep = self.current
        if ep is None or not self.playing:
            return
        img = self.frames.cached(ep.id, self.step, SIZE)
        if img is None:
            return
        self.query_one(FrameView).show(img, f"episode {ep.id} · step {self.step}/{ep.length}")
        self.step = self.step + 1 if self.step < ep.length else 0

    def action_play(self) -> None:
        self.playing = not self.playing

    def action_restart(self) -> None:
        self.step = 0

    def action_back(self) -> None:
        self.app.pop_screen()
