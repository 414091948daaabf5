"""A goal's settings in the app: proposed by a preset when the goal is made, shown and changed
on the Goals screen, and used by the training dialog."""

from collections.abc import Callable
from pathlib import Path

import pytest
from textual import events
from textual.pilot import Pilot
from textual.widgets import Checkbox, DataTable, Input, Label, Static

from core.common.errors import PrimerError
from core.store.goals import get_goal, set_goal_settings
from core.store.workspace import Workspace
from tui.app import PrimerApp
from tui.screens.goal_settings import GoalSettingsModal
from tui.screens.goals import GoalsScreen
from tui.screens.label import LabelScreen
from tui.screens.train_setup import TrainPrimitiveModal

MakeApp = Callable[..., PrimerApp]


async def test_goal_picker_proposes_a_presets_settings(make_app: MakeApp, ws_path: Path) -> None:
    app = make_app(screen="label", goal="stable", episode=1)
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.press("g")
        await pilot.pause()
        await pilot.press(*"left")
        await pilot.pause()
        hint = str(app.screen.query_one("#goal-preset", Label).render())
        assert "lunarlander:left" in hint and "ignores 0,1" in hint and "absorbing end" in hint
        await pilot.press("enter")
        await pilot.pause()
        assert isinstance(app.screen, LabelScreen) and app.screen.goal_name == "left"
    with Workspace.open(ws_path) as ws:
        left = get_goal(ws, "left")
        assert (left.ignore, left.absorbing, left.preset) == ((0, 1), True, "lunarlander:left")


async def test_goals_screen_shows_and_changes_settings(make_app: MakeApp, ws_path: Path) -> None:
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        table = app.screen.query_one("#goal-table", DataTable)
        assert table.get_row("stable")[-1] == "-"
        await pilot.press("o")
        await pilot.pause()
        assert isinstance(app.screen, GoalSettingsModal)
        await pilot.press(*"0,9", "enter")
        await pilot.pause()
        assert isinstance(app.screen, GoalSettingsModal)  # stays open with what was typed
        assert "0..7" in str(app.screen.query_one("#train-error", Static).render())
        await pilot.press("backspace", "1", "tab", "space")  # ignores 0,1; absorbing end on
        await pilot.click("#goal-ignore")
        await pilot.press("enter")
        await pilot.pause()
        assert isinstance(app.screen, GoalsScreen)
        assert app.screen.query_one("#goal-table", DataTable).get_row("stable")[-1] == (
            "ignores 0,1 · absorbing end"
        )
    with Workspace.open(ws_path) as ws:
        stable = get_goal(ws, "stable")
        assert (stable.ignore, stable.absorbing) == ((0, 1), True)


async def test_goal_settings_set_the_support_and_the_discount(make_app: MakeApp, ws_path: Path) -> None:
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        await pilot.pause()
        await pilot.press("o")
        await pilot.pause()
        modal = app.screen
        assert isinstance(modal, GoalSettingsModal)
        assert modal.query_one("#goal-gamma", Input).value == ""  # unset: PPO's own
        modal.query_one("#goal-support", Checkbox).value = True
        modal.query_one("#goal-gamma", Input).value = "1.5"
        await pilot.press("enter")
        await pilot.pause()
        assert app.screen is modal and "gamma" in str(modal.query_one("#train-error", Static).render())
        modal.query_one("#goal-gamma", Input).value = "0.99"
        await pilot.click("#goal-ignore")
        await pilot.press("enter")
        await pilot.pause()
        assert isinstance(app.screen, GoalsScreen)
        row = app.screen.query_one("#goal-table", DataTable).get_row("stable")
        assert row[-1] == "support: positives · gamma 0.99"
    with Workspace.open(ws_path) as ws:
        stable = get_goal(ws, "stable")
        assert (stable.support_of, stable.gamma) == ("positives", 0.99)


def with_discriminator(ws_path: Path) -> None:
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator
    from tests.tui.test_goals_and_jobs import label_some

    label_some(ws_path)
    with Workspace.open(ws_path) as ws:
        train_discriminator(ws, "stable", DiscriminatorConfig(max_epochs=10, patience=5))


async def training_dialog(pilot: Pilot[None]) -> TrainPrimitiveModal:
    await pilot.pause()
    modal = TrainPrimitiveModal(pilot.app.screen.ws, "stable")  # type: ignore[attr-defined]
    await pilot.app.push_screen(modal)
    await pilot.pause()
    return modal


async def test_training_dialog_starts_from_the_goals_absorbing_end(make_app: MakeApp, ws_path: Path) -> None:
    from core.jobs.kinds.goal_primitive import goal_primitive_spec
    from core.study.casestudy import env_study_config

    with_discriminator(ws_path)
    with Workspace.open(ws_path) as ws:
        set_goal_settings(ws, "stable", absorbing=True)
        # The dialog's defaults are the job's own, with the env's case study's primitive budget.
        steps = env_study_config(ws.env_id).primitive_steps
        default = goal_primitive_spec(ws, "stable", "stable", steps)
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        modal = await training_dialog(pilot)
        absorbing = modal.query_one("#prim-absorbing", Checkbox)
        assert absorbing.value is True
        assert modal.answer() == default
        assert modal.answer().ppo.absorbing is True
        absorbing.value = False
        assert modal.answer().ppo.absorbing is False


async def test_training_dialog_starts_from_the_goals_discount(make_app: MakeApp, ws_path: Path) -> None:
    with_discriminator(ws_path)
    with Workspace.open(ws_path) as ws:
        set_goal_settings(ws, "stable", gamma=0.99)
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        modal = await training_dialog(pilot)
        gamma = modal.query_one("#prim-gamma", Input)
        assert gamma.value == "0.99" and modal.answer().ppo.gamma == 0.99
        gamma.value = "0.95"
        assert modal.answer().ppo.gamma == 0.95
        gamma.value = "often"
        with pytest.raises(PrimerError, match="gamma"):
            modal.answer()
        gamma.value = "0.99"
        after = modal.query_one("#prim-after", Input)
        assert after.value == "" and modal.answer().after is None  # the env's start
        after.value = "nope"
        with pytest.raises(PrimerError, match="no primitive"):
            modal.answer()


async def test_training_dialog_sets_an_end_at_the_goal(make_app: MakeApp, ws_path: Path) -> None:
    from core.store.option_ends import GoalEnd

    with_discriminator(ws_path)
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        modal = await training_dialog(pilot)
        assert modal.answer().ends is None  # a fixed segment unless asked
        rule = modal.query_one("#prim-end-rule", Input)
        assert rule.disabled  # a rule that would not be taken cannot be typed
        modal.query_one("#prim-ends", Checkbox).value = True
        await pilot.pause()
        assert not rule.disabled
        assert modal.answer().ends == GoalEnd()
        rule.value = "0.8 5 120"
        assert modal.answer().ends == GoalEnd(0.8, 5, 120)
        for bad, said in (
            ("0.8, 5", "three numbers"),
            ("1.0, 3, 200", "below 1"),
            ("0.9, 300, 200", "cannot end"),
            ("0.9, 3, 1e9", "its longest run is a whole number, not '1e9'"),
            ("nan, 3, 200", "its probability is a number, not 'nan'"),
            ("0.9, 1_0, 200", "its steps in a row is a whole number, not '1_0'"),
        ):
            rule.value = bad
            with pytest.raises(PrimerError, match=said):
                modal.answer()
        # The whole dialog fits the smallest window it is used in: its last field is on screen.
        assert rule.region.bottom <= 24 and rule.region.height > 0


async def test_a_tab_typed_right_after_ticking_the_end_reaches_the_rule(
    make_app: MakeApp, ws_path: Path
) -> None:
    """Space then Tab in one read: the rule field is enabled by the tick before the Tab moves on,
    so the Tab lands on it (it skipped it while the tick was a message handled later)."""
    with_discriminator(ws_path)
    app = make_app(screen="goals")
    async with app.run_test(size=(80, 24)) as pilot:
        modal = await training_dialog(pilot)
        modal.query_one("#prim-ends", Checkbox).focus()
        await pilot.pause()
        for key, char in (("space", " "), ("tab", None)):  # posted before either is handled
            app.post_message(events.Key(key, char))
        await pilot.pause(0.2)
        assert app.focused is modal.query_one("#prim-end-rule", Input)


async def test_training_dialog_offers_a_seed_no_primitive_of_the_goal_used(
    make_app: MakeApp, ws_path: Path
) -> None:
    from stable_baselines3 import PPO

    from core.envs.env import make_env
    from core.learn.ppo import PPOConfig
    from core.learn.primitive_config import Candidate, GoalConfig
    from core.learn.primitives import register_primitive

    with_discriminator(ws_path)
    with Workspace.open(ws_path) as ws:
        model = PPO("MlpPolicy", make_env(ws.env_id), n_steps=64, batch_size=64, device="cpu")
        config = GoalConfig(
            ppo=PPOConfig(seed=4),
            steps=0,
            goal="stable",
            discriminator_version=1,
            candidates=tuple(Candidate(seed, 0.0) for seed in (3, 4, 5)),
        )
        register_primitive(ws, model, "s1", "goal", "stable", None, None, config, steps=0, seconds=0.0)
    app = make_app(screen="goals")
    async with app.run_test(size=(120, 40)) as pilot:
        modal = await training_dialog(pilot)
        assert modal.answer().ppo.seed == 6
        modal.query_one("#prim-seed", Input).value = "-1"
        with pytest.raises(PrimerError, match="seed"):
            modal.answer()


def test_a_job_started_from_the_app_says_its_steps_in_whole_rollouts() -> None:
    from core.learn.ppo import PPOConfig
    from tui.screens.goals import rounded

    assert rounded(PPOConfig(), 23) == (
        "; PPO learns in whole rollouts (16 x 128): each run trains 2,048 steps, not 23"
    )
    assert rounded(PPOConfig(), 4096) == ""


def test_the_ends_column_says_how_each_primitive_ends() -> None:
    from core.learn.ppo import PPOConfig
    from core.learn.primitive_config import GoalConfig, OverConfig, PrimitiveConfig
    from core.learn.primitives import PrimitiveInfo
    from core.store.option_ends import GoalEnd
    from tui.screens.goals import ends_text

    def info(config: PrimitiveConfig) -> PrimitiveInfo:
        return PrimitiveInfo(1, "p", "goal", "stable", "models/primitives/p", config, 0, 0.0, None, 0.0)

    goal = GoalConfig(PPOConfig(), 10, "stable", 1)
    assert ends_text(info(goal)) == "fixed"
    assert (
        ends_text(info(GoalConfig(PPOConfig(), 10, "stable", 1, ends=GoalEnd(0.9, 3, 150)))) == "at goal ≤150"
    )
    after = GoalConfig(
        PPOConfig(), 10, "stable", 1, ends=GoalEnd(0.9, 3, 150), after="fetch", after_share=1.0
    )
    assert ends_text(info(after)) == "at goal ≤150, after fetch"
    over = OverConfig(PPOConfig(), 10, ("a", "b"), 20, "goal", "stable", 1)
    assert ends_text(info(over)) == "over 2"
