"""The Primer Textual app: owns the workspace and the frame service for its screens."""

import asyncio
import contextlib
import signal
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from textual import events, work
from textual.actions import ActionParseResult
from textual.dom import DOMNode
from textual.geometry import Size
from textual.notifications import SeverityLevel

from core.common.errors import PrimerError
from core.common.text import shown
from core.feedback.preview_worker import warm_up
from core.store.frames import FrameService
from core.store.goals import remember_goal, remembered_goal
from core.store.option_ends import GoalEnd
from core.store.workspace import Workspace
from tui.driver import HangupSafeDriver, end_within
from tui.keys import OrderedKeysApp
from tui.paste import InputDropped
from tui.screens.base import PrimerScreen, ReopenedScreen
from tui.window import MAX_COLUMNS, MAX_LINES, too_large

EXIT_GRACE = 10.0
"""Seconds a quit app has to end its own way before its process is ended (`end_within`)."""
WRITE_WAIT = 3.0
"""Seconds a write of the app waits for another process's to end (`Workspace.wait_for_writers`)."""
SCREENS = ("episodes", "label", "goals", "jobs", "demo", "judge", "evaluation", "compare")
"""The app's screens by name: a screen opens another with `PrimerScreen.open(name, ...)`."""
KEPT = ("label",)
"""Screens made once and kept while the app runs (`ReopenedScreen`): the label screen opened in
0.3-0.5 s when made each time, 0.1 s kept (measured), and a person opens it hundreds of times."""


def screen_class(name: str) -> type[PrimerScreen[Any]]:
    """The screen of that name, imported when first opened: the goals, demonstration and judge
    screens pull in torch and SB3, which the first screen, the episode browser, does not need
    (the app imported in 0.5 s without them, in 5.4 s with them)."""
    match name:
        case "episodes":
            from tui.screens.episodes import EpisodesScreen

            return EpisodesScreen
        case "label":
            from tui.screens.label import LabelScreen

            return LabelScreen
        case "goals":
            from tui.screens.goals import GoalsScreen

            return GoalsScreen
        case "jobs":
            from tui.screens.jobs import JobsScreen

            return JobsScreen
        case "demo":
            from tui.screens.demo import DemoScreen

            return DemoScreen
        case "judge":
            from tui.screens.judge import JudgeScreen

            return JudgeScreen
        case "evaluation":
            from tui.screens.evaluation import EvaluationScreen

            return EvaluationScreen
        case "compare":
            from tui.screens.compare import CompareScreen

            return CompareScreen
    raise ValueError(f"no screen {name!r}; the screens are {', '.join(SCREENS)}")


class PrimerApp(OrderedKeysApp[None]):
    """Browse episodes and label goal states; `screen="label"` opens straight to labelling."""

    CSS_PATH = "primer.tcss"
    TITLE = "Primer"
    ENABLE_COMMAND_PALETTE = False

    def __init__(
        self,
        workspace: Path,
        image_cls: type[Any],
        screen: str = "episodes",
        goal: str | None = None,
        episode: int | None = None,
        step: int = 0,
        primitives: list[str] | None = None,
        segment: int = 20,
        seed: int | None = None,
        compare: Path = Path("data/compare"),
        ends: GoalEnd | None = None,
    ) -> None:
        super().__init__(driver_class=HangupSafeDriver)  # headless under run_test, as ever
        self.ws = Workspace.open(workspace)
        # A key's write waits this long for another process's on the UI thread, where neither
        # keys nor SIGTERM are handled meanwhile; then it is refused in a toast, nothing lost.
        self.ws.wait_for_writers(WRITE_WAIT)
        self.frames = FrameService(self.ws)
        self.image_cls = image_cls
        self._goal = goal or remembered_goal(self.ws)
        self._start = (screen, episode, step)
        self._demo = (primitives or [], segment, seed, ends)
        self.compare = compare
        """Folder of the comparison the compare screen shows."""
        self._said_too_large = False
        self.told: set[str] = set()
        """Damaged rows already said in a toast while the app runs (`PrimerScreen.tell_once`)."""

    @property
    def goal(self) -> str | None:
        """The goal being labelled; remembered in the workspace for the next start."""
        return self._goal

    @goal.setter
    def goal(self, name: str | None) -> None:
        self._goal = name
        if name is not None:
            with contextlib.suppress(PrimerError):  # a goal removed meanwhile is simply not kept
                remember_goal(self.ws, name)

    def notify(
        self,
        message: str,
        *,
        title: str = "",
        severity: SeverityLevel = "information",
        timeout: float | None = None,
        markup: bool = False,
    ) -> None:
        """A toast, always plain text: its words quote names, paths and refusals that may hold
        brackets, backslashes or escapes, which are shown as they are, never acted on."""
        super().notify(
            shown(str(message), 600), title=shown(title, 80), severity=severity, timeout=timeout, markup=False
        )

    def exit(self, result: Any = None, return_code: int = 0, message: Any = None) -> None:
        """End the app; the process ends a few seconds later in any case (`end_within`, armed
        first: whatever happens in Textual's own exit)."""
        if not self.is_headless:
            end_within(EXIT_GRACE, return_code)
        super().exit(result, return_code, message)

    def action_help_quit(self) -> None:
        """Ctrl+C (which Textual keeps for copying): how to quit, said in plain words (Textual's
        own note is marked up, and toasts here are plain text)."""
        keys = [
            self.get_key_display(active.binding)
            for active in self.active_bindings.values()
            if active.binding.action in ("quit", "app.quit")
        ]
        how = f"press {keys[0]}" if keys else "press q on the episodes screen"
        self.notify(f"Ctrl+C does not quit: {how} to quit the app", title="Do you want to quit?")

    def _signalled(self, loop: asyncio.AbstractEventLoop, code: int) -> None:
        """SIGTERM, SIGHUP or SIGINT: the forced end is armed at once; the app ends as `q` ends it."""
        if not self.is_headless:
            end_within(EXIT_GRACE, code)
        with contextlib.suppress(RuntimeError):  # the loop has closed: the app is ending already
            loop.call_soon_threadsafe(self.exit, None, code)

    async def run_action(
        self,
        action: "str | ActionParseResult",
        default_namespace: DOMNode | None = None,
        namespaces: Mapping[str, DOMNode] | None = None,
    ) -> bool:
        """Every key's action, with what the workspace refused (a write to a read-only or full
        disk, a row gone meanwhile) said in a toast: the person can go on, and nothing that
        was stored is lost. Anything else is a bug and still ends the app with its traceback."""
        try:
            return await super().run_action(action, default_namespace, namespaces)
        except PrimerError as exc:
            self.notify(shown(str(exc), 400), severity="error", timeout=8, markup=False)
            return True

    def on_mount(self) -> None:
        # A dropped SSH session (SIGHUP), a `kill` (SIGTERM) or an interrupt sent to it (SIGINT:
        # Ctrl+C in its own window is a key, not this) ends the app as `q` does: the
        # terminal is restored, and the preview workers and pollers end with it. Its exit code
        # is the signal's, as a shell reports one (128 + its number), so a supervisor can tell.
        # A plain handler, not the event loop's: it runs between two bytecodes of whatever the
        # main thread is doing, so the forced end is armed even while the loop is busy for long.
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
            with contextlib.suppress(RuntimeError, ValueError):  # not the main thread (tests)
                signal.signal(sig, lambda signum, _frame: self._signalled(loop, 128 + signum))
        if not self.is_headless:
            self.set_timer(1.0, self.warm_preview_workers)
        self.open_screen("episodes")
        screen, episode, step = self._start
        if screen == "label" and episode is not None:
            self.open_screen("label", episode, self.goal, step)
        elif screen in ("goals", "jobs"):
            self.open_screen(screen)
        elif screen == "demo":
            self.open_screen("demo", *self._demo)
        elif screen == "judge" and self._demo[0]:
            self.open_screen("judge", self._demo[0][0])
        elif screen == "compare":
            self.open_screen("compare", self.compare)

    def open_screen(self, name: str, *args: Any) -> None:
        if name not in KEPT:
            self.push_screen(screen_class(name)(*args))
            return
        if not self.is_screen_installed(name):
            self.install_screen(screen_class(name)(*args), name)
        else:
            screen = self.get_screen(name)
            assert isinstance(screen, ReopenedScreen)
            screen.reopen(*args)
            if screen in self.screen_stack:  # already open beneath another: it shows the new place
                return
        self.push_screen(name)

    @work(thread=True, group="warm-up")
    def warm_preview_workers(self) -> None:
        """A demonstration's preview workers start warm: the server they fork from imports
        torch and the envs now, in its own process, while the person looks at episodes."""
        with contextlib.suppress(Exception):  # without it, the workers just start slower
            warm_up()

    def on_input_dropped(self, message: InputDropped) -> None:
        self.notify(
            f"{message.characters:,} characters of input were ignored: they came faster than anyone"
            " types (a paste the terminal did not mark as one, or the rest of one)",
            severity="warning",
            timeout=8,
        )

    def on_resize(self, event: events.Resize) -> None:
        """A window grown past what the app can draw (the launch refuses to start in one) is
        drawn in its top-left `MAX_COLUMNS` x `MAX_LINES`, and said once: the gigabytes of cells
        a full draw would take are never taken, and the app, a demonstration in it, goes on.
        Textual's own handler runs after this one, with the event as it is left here."""
        why = too_large(event.size.width, event.size.height)
        if why:
            if not self._said_too_large:
                self._said_too_large = True
                self.notify(f"{why}; drawn in its top-left corner", severity="warning", timeout=10)
            size = Size(min(event.size.width, MAX_COLUMNS), min(event.size.height, MAX_LINES))
            event.size = event.virtual_size = event.container_size = size

    def on_unmount(self) -> None:
        self.frames.close()
        self.ws.close()
