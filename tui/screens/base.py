"""What every Primer screen reaches through its app: the workspace, frames, image class."""

from typing import TYPE_CHECKING, Any, TypeVar

from textual.binding import Binding
from textual.screen import Screen

from core.store.frames import FrameService
from core.store.workspace import Workspace

if TYPE_CHECKING:
    from tui.app import PrimerApp

ResultT = TypeVar("ResultT")


class PrimerScreen(Screen[ResultT]):
    """A screen of the Primer app, with typed access to what the app owns.

    `?` opens the list of all its keys; `HELP_TITLE` names the screen there and
    `HELP_NOTES` says what its words and numbers mean.
    """

    BINDINGS = [Binding("question_mark", "help", "keys", key_display="?")]
    HELP_TITLE = "Primer"
    HELP_NOTES = ""

    def action_help(self) -> None:
        from tui.screens.help import KeysHelp, screen_keys

        self.app.push_screen(KeysHelp(self.HELP_TITLE, screen_keys(self), self.HELP_NOTES))

    @property
    def primer(self) -> "PrimerApp":
        from tui.app import PrimerApp

        assert isinstance(self.app, PrimerApp)
        return self.app

    @property
    def ws(self) -> Workspace:
        return self.primer.ws

    @property
    def frames(self) -> FrameService:
        return self.primer.frames

    @property
    def image_cls(self) -> type[Any]:
        return self.primer.image_cls
