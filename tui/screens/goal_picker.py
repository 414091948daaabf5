"""Pick a goal to label, or create one, without leaving the keyboard.

The name field has the focus, so typing a new name and enter creates it; with the
field empty, up/down move through the goals and enter picks the highlighted one.
A name that a shipped preset of this env has (`stable` for LunarLander) proposes
the preset's features and settings, shown as it is typed, and the goal takes them.
"""

import contextlib
from typing import TYPE_CHECKING

from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.widgets import Checkbox, Input, Label, OptionList
from textual.widgets.option_list import Option

from core.common.errors import PrimerError
from core.common.lists import index_ranges
from core.common.text import shown
from core.store.goals import add_goal, add_goal_from_preset, list_goals
from core.store.labels import label_counts
from core.store.workspace import Workspace
from tui.markup import lit
from tui.screens.dialog import Dialog
from tui.widgets.check import Check
from tui.widgets.fields import field

if TYPE_CHECKING:
    from core.store.presets import Preset


class GoalPicker(Dialog[str | None]):
    """Dismisses with the chosen or newly created goal's name, or None."""

    BINDINGS = [
        Binding("escape", "cancel", "cancel"),
        Binding("up", "highlight(-1)", "previous goal", show=False),
        Binding("down", "highlight(1)", "next goal", show=False),
        Binding("enter", "choose", show=False),  # from the checkbox: as from the name field
    ]

    def __init__(self, ws: Workspace, current: str | None = None) -> None:
        super().__init__()
        self.ws = ws
        self.current = current
        self._presets: dict[str, Preset] | None = None

    def compose(self) -> ComposeResult:
        damaged: list[str] = []  # a damaged goal row is left out of the list, and said
        goals = list_goals(self.ws, damaged)
        for problem in damaged[:3]:
            self.app.notify(shown(problem, 400), severity="error", timeout=10, markup=False)
        with Vertical(id="goal-picker"):
            yield Label("Goal to label  (↑/↓ then enter: choose · or type a new name · esc: cancel)")
            options = []
            for g in goals:
                c = label_counts(self.ws, g.name)
                options.append(
                    Option(
                        f"{lit(g.name, 40):<16} {lit(g.features):<10} +{c['positive']} −{c['negative']}",
                        id=g.name,
                    )
                )
            yield OptionList(*options, id="goal-list")
            yield field(placeholder="new goal name (empty: the highlighted one)", id="goal-name")
            yield Check("about what the agent does too (obs+action)", id="goal-action")
            yield Label("", id="goal-preset")

    def on_mount(self) -> None:
        goal_list = self.query_one(OptionList)
        self.query_one(Input).focus()
        if goal_list.option_count and self.current:
            with contextlib.suppress(Exception):  # an unknown id keeps the default highlight
                goal_list.highlighted = goal_list.get_option_index(self.current)

    @on(OptionList.OptionSelected)
    def chosen(self, event: OptionList.OptionSelected) -> None:
        self.dismiss(event.option.id)

    def action_highlight(self, delta: int) -> None:
        goal_list = self.query_one(OptionList)
        if goal_list.option_count:
            now = goal_list.highlighted if goal_list.highlighted is not None else -delta
            goal_list.highlighted = max(0, min(goal_list.option_count - 1, now + delta))

    def _preset(self, name: str) -> "Preset | None":
        """The preset a new goal of this name takes; the env's presets are read once, not on
        every key typed."""
        if self._presets is None:
            from core.store.presets import presets_for

            try:
                self._presets = presets_for(self.ws.env_id)
            except PrimerError:  # a damaged preset file proposes nothing
                self._presets = {}
        return self._presets.get(name)

    @on(Input.Changed)
    def propose(self, event: Input.Changed) -> None:
        preset = self._preset(event.value.strip())
        hint = ""
        if preset is not None:
            ignore = f", ignores {index_ranges(preset.ignore)}" if preset.ignore else ""
            end = ", absorbing end" if preset.absorbing else ""
            hint = (
                f"[dim]preset {lit(preset.name)}: {lit(preset.features)}{ignore}{end} (it will be used)[/dim]"
            )
        self.query_one("#goal-preset", Label).update(hint)

    @on(Input.Submitted)
    def create(self, event: Input.Submitted) -> None:
        self.action_choose()

    def action_choose(self) -> None:
        name = self.query_one("#goal-name", Input).value.strip()
        if not name:
            goal_list = self.query_one(OptionList)
            if goal_list.highlighted is not None:
                self.dismiss(goal_list.get_option_at_index(goal_list.highlighted).id)
            return
        features = "obs+action" if self.query_one(Checkbox).value else "obs"
        preset = self._preset(name)
        try:
            if preset is not None and not any(g.name == name for g in list_goals(self.ws, [])):
                add_goal_from_preset(self.ws, name, preset.name)
            else:
                add_goal(self.ws, name, features)
        except PrimerError as exc:
            if "already exists" not in str(exc):
                self.notify(str(exc), severity="error")
                return
        self.dismiss(name)

    def action_cancel(self) -> None:
        self.dismiss(None)
