"""What every Primer screen reaches through its app: the workspace, frames, image class, and
the other screens by name.

A screen opens another by its name (`self.open("label", episode, goal, step)`): the app holds
the screens (`tui.app.SCREENS`), so no screen imports another one and each knows only this
module and the modal dialogs it asks.
"""

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Generic, Protocol, TypeVar, runtime_checkable

from textual import events
from textual.binding import Binding
from textual.message import Message
from textual.screen import Screen
from textual.widgets import Input

from core.common.errors import PrimerError
from core.common.text import shown
from core.store.frames import FrameService
from core.store.workspace import Workspace
from tui.screens.help import KeysHelp, screen_keys

ResultT = TypeVar("ResultT")
ReadT = TypeVar("ReadT")


@runtime_checkable
class Host(Protocol):
    """What a screen may use of the app it runs in (`tui.app.PrimerApp`)."""

    ws: Workspace
    frames: FrameService
    image_cls: type[Any]
    compare: Path
    """Folder of the comparison the compare screen shows."""
    goal: str | None
    """The goal being labelled; remembered in the workspace for the next start."""
    told: set[str]
    """Damaged rows already said in a toast while the app runs (`PrimerScreen.tell_once`)."""

    def open_screen(self, name: str, *args: Any) -> None:
        """Push the screen of that name, made with `args`."""
        ...


@runtime_checkable
class ReopenedScreen(Protocol):
    """A screen the app makes once and keeps (`tui.app.KEPT`): opening it again by name hands it
    the new arguments, which it shows once it is back on top."""

    def reopen(self, *args: Any) -> None: ...


@dataclass
class WorkerRead(Message, Generic[ReadT]):
    """What a worker read for a screen (`PrimerScreen.read_in_worker`), and what shows it there.
    Posted to the screen, so a screen closed meanwhile simply never gets it."""

    value: ReadT
    show: Callable[[ReadT], None]


class PrimerScreen(Screen[ResultT]):
    """A screen of the Primer app, with typed access to what the app owns.

    `?` opens the list of all its keys; `HELP_TITLE` names the screen there and
    `HELP_NOTES` says what its words and numbers mean.
    """

    BINDINGS = [Binding("question_mark", "help", "keys", key_display="?")]
    HELP_TITLE = "Primer"
    HELP_NOTES = ""
    _read_failure: str | None = None
    """What the last read in a worker was refused with (said once), None once one succeeds."""

    def action_help(self) -> None:
        self.app.push_screen(KeysHelp(self.HELP_TITLE, screen_keys(self), self.HELP_NOTES))

    def on_paste(self, event: events.Paste) -> None:
        """A paste that no text field took (it reaches the screen): said, not dropped unsaid.
        Its text is never taken as keys (`n` labels a frame)."""
        if event.text.strip() and not isinstance(self.focused, Input):
            self.notify("a paste does nothing here: no text field has the focus", severity="warning")

    @property
    def primer(self) -> Host:
        assert isinstance(self.app, Host)
        return self.app

    def read_in_worker(
        self,
        read: Callable[[], ReadT],
        show: Callable[[ReadT], None],
        group: str = "poll",
        quiet: bool = False,
    ) -> None:
        """`read()` in a worker thread, where it may take the database and the files as long as it
        needs; what it read goes to `show` on the UI thread. A newer read of the same `group`
        replaces one still running. What the workspace refuses is said in a toast (not with
        `quiet`: a check the next key press repeats)."""
        self.run_worker(partial(self._read, read, show, quiet), thread=True, exclusive=True, group=group)

    def on_worker_read(self, message: WorkerRead[Any]) -> None:
        message.stop()
        try:
            message.show(message.value)
        except PrimerError as exc:  # what it read next refused (a goal deleted meanwhile): said once
            self.tell_once([str(exc)])

    def _read(self, read: Callable[[], ReadT], show: Callable[[ReadT], None], quiet: bool) -> None:
        try:
            value = read()
        except PrimerError as exc:
            # Said once, not at every poll, until a read succeeds again.
            if not quiet and str(exc) != self._read_failure:
                self.app.call_from_thread(self.notify, shown(str(exc), 400), severity="error", markup=False)
            self._read_failure = str(exc)
            return
        self._read_failure = None
        self.post_message(WorkerRead(value, show))  # thread-safe, and dropped by a closed screen

    def tell_once(self, problems: list[str]) -> None:
        """Toast each damaged row left out of what this screen shows, once while the app runs
        (a screen opened again does not say it again)."""
        for problem in problems[:3]:
            if problem not in self.primer.told:
                self.primer.told.add(problem)
                self.notify(shown(problem, 400), severity="error", timeout=10, markup=False)

    def selection(self) -> tuple[int, int] | None:
        """The episode and step the person has selected on this screen, if it selects one."""
        return None

    def open(self, name: str, *args: Any) -> None:
        """Open the screen of that name (`tui.app.SCREENS`) on top of this one."""
        self.primer.open_screen(name, *args)

    @property
    def ws(self) -> Workspace:
        return self.primer.ws

    @property
    def frames(self) -> FrameService:
        return self.primer.frames

    @property
    def image_cls(self) -> type[Any]:
        return self.primer.image_cls
