"""What every Primer screen reaches through its app: the workspace, frames, image class."""

from typing import TYPE_CHECKING, Any, TypeVar

from textual.screen import Screen

from core.frames import FrameService
from core.workspace import Workspace

if TYPE_CHECKING:
    from tui.app import PrimerApp

ResultT = TypeVar("ResultT")


class PrimerScreen(Screen[ResultT]):
    """A screen of the Primer app, with typed access to what the app owns."""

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
