"""Start the app from the CLI: detect the terminal's pictures first, then run."""

from pathlib import Path

from tui.images import image_class


def run(
    workspace: Path,
    screen: str = "episodes",
    goal: str | None = None,
    episode: int | None = None,
    image_protocol: str = "auto",
    primitives: list[str] | None = None,
    segment: int = 20,
    seed: int | None = None,
    compare: Path = Path("data/compare"),
) -> int:
    image_cls = image_class(image_protocol)  # must precede App.run()
    from tui.app import PrimerApp

    app = PrimerApp(
        workspace,
        image_cls,
        screen=screen,
        goal=goal,
        episode=episode,
        primitives=primitives,
        segment=segment,
        seed=seed,
        compare=compare,
    )
    app.run()
    return int(app.return_code or 0)
