"""Env kits: found by env id, added by a user without touching core, checked when loaded."""

import json
import re
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from core.common.errors import PrimerError
from core.envs import kits as envkits
from core.envs.env import make_env
from core.envs.kits import GenericKit, kit_for
from core.envs.kits import registry as reg
from core.envs.thumbs import RenderThumbnailer, thumbnailer_for


@pytest.fixture
def fresh_registry(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(reg, "_registered", [])
    monkeypatch.setattr(reg, "_loaded", None)


def test_lunarlander_has_its_kit_and_every_other_env_the_generic_one() -> None:
    assert kit_for("LunarLander-v3").name == "lunarlander"
    assert kit_for("LunarLander-v3").success_name == "landing"
    assert kit_for("CartPole-v1") is envkits.GENERIC
    assert isinstance(thumbnailer_for("CartPole-v1"), RenderThumbnailer)
    assert not thumbnailer_for("LunarLander-v3").needs_render_mode


def test_generic_success_follows_is_success() -> None:
    kit = GenericKit()
    assert kit.success(None, None, 0.0, True, {"is_success": True}) is True
    assert kit.success(None, None, 0.0, True, {"is_success": 0}) is False
    assert kit.success(None, None, 1.0, True, {}) is None


def test_lunar_success_is_a_landing_between_the_flags() -> None:
    from gymnasium.envs.box2d.lunar_lander import heuristic

    kit = kit_for("LunarLander-v3")
    env = make_env("LunarLander-v3")
    outcomes = []
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        while True:
            obs, r, term, trunc, info = env.step(int(heuristic(env.unwrapped, obs)))
            if term or trunc:
                break
        outcomes.append(kit.success(env, obs, float(r), bool(term), info))
        expected = bool(term and not env.unwrapped.lander.awake and abs(obs[0]) <= 0.2)
        assert outcomes[-1] == expected
    assert any(outcomes)
    env.close()


class BoxKit(GenericKit):
    name = "mybox"
    success_name = "goal"
    success_past = "reached"

    def handles(self, env_id: str) -> bool:
        return env_id.startswith("MountainCar")

    def success(self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]) -> bool:
        return bool(terminated)


def test_a_user_kit_from_a_module_named_in_the_environment(
    fresh_registry: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    module = types.ModuleType("my_primer_kits")
    module.KIT = BoxKit  # type: ignore[attr-defined]  # a class is made into a kit
    monkeypatch.setitem(sys.modules, "my_primer_kits", module)
    monkeypatch.setenv(reg.ENV_VAR, "my_primer_kits")
    assert kit_for("MountainCar-v0").name == "mybox"
    assert kit_for("LunarLander-v3").name == "lunarlander"
    assert [k.name for k in envkits.known_kits()] == ["mybox", "lunarlander", "minigrid", "generic"]


def test_a_registered_kit_is_asked_first(fresh_registry: None) -> None:
    class Mine(BoxKit):
        name = "mine"

        def handles(self, env_id: str) -> bool:
            return env_id.startswith("LunarLander")

    envkits.register_kit(Mine())
    assert kit_for("LunarLander-v3").name == "mine"


def test_broken_kits_are_refused_with_a_clear_message(
    fresh_registry: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(reg.ENV_VAR, "no_such_module_here")
    with pytest.raises(PrimerError, match="cannot load the env kit 'no_such_module_here'"):
        kit_for("CartPole-v1")
    monkeypatch.setattr(reg, "_loaded", None)
    module = types.ModuleType("half_kit")
    module.KIT = object()  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "half_kit", module)
    monkeypatch.setenv(reg.ENV_VAR, "half_kit")
    with pytest.raises(PrimerError, match=r"is not an env kit .*subclass core\.envs\.kits\.GenericKit"):
        kit_for("CartPole-v1")


def test_kits_that_fail_in_any_way_are_refused_in_one_line(
    fresh_registry: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A kit module raising at import (RuntimeError, SyntaxError), a kit class whose constructor
    raises, and a kit whose handles() raises: each a PrimerError naming it, never a traceback."""
    (tmp_path / "raising_kit.py").write_text("raise RuntimeError('boom at import')\n")
    (tmp_path / "syntax_kit.py").write_text("def (:\n")
    (tmp_path / "closing_kit.py").write_text("raise GeneratorExit('gen')\n")  # past Exception
    (tmp_path / "chatty_kit.py").write_text("print('hello from a kit')\nraise RuntimeError('then boom')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for name, words in (
        ("raising_kit", "RuntimeError: boom at import"),
        ("syntax_kit", "SyntaxError"),
        ("closing_kit", "GeneratorExit: gen"),
        ("chatty_kit", "RuntimeError: then boom"),
    ):
        monkeypatch.setattr(reg, "_loaded", None)
        monkeypatch.setenv(reg.ENV_VAR, name)
        with pytest.raises(PrimerError, match=re.escape(words)):
            kit_for("CartPole-v1")
    assert "hello from a kit" in capsys.readouterr().err  # never on stdout, where JSON goes

    class Fails(GenericKit):
        def __init__(self) -> None:
            raise ValueError("no constructor today")

    class Asks(GenericKit):
        name = "asks"

        def handles(self, env_id: str) -> bool:
            raise KeyError(env_id)

    class Closes(GenericKit):  # a subclass of a built-in kit is named by its own class too
        def handles(self, env_id: str) -> bool:
            raise GeneratorExit(env_id)

    for kit, words in (
        (Fails, "fails to construct (ValueError: no constructor today)"),
        (Asks, "'asks"),
        (Closes, "generic (tests.core.test_envkits."),
    ):
        module = types.ModuleType("odd_kit")
        module.KIT = kit  # type: ignore[attr-defined]
        monkeypatch.setitem(sys.modules, "odd_kit", module)
        monkeypatch.setattr(reg, "_loaded", None)
        monkeypatch.setenv(reg.ENV_VAR, "odd_kit")
        with pytest.raises(PrimerError, match=re.escape(words)):
            kit_for("CartPole-v1")


def test_kits_whose_very_name_or_message_fails_are_refused_in_one_line(
    fresh_registry: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A kit whose `name` property raises, and a module raising an exception whose own message
    raises: still a PrimerError that says what failed."""

    class Nameless(GenericKit):
        @property
        def name(self) -> str:  # type: ignore[override]
            raise RuntimeError("no name")

    module = types.ModuleType("nameless_kit")
    module.KIT = Nameless  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "nameless_kit", module)
    monkeypatch.setattr(reg, "_loaded", None)
    monkeypatch.setenv(reg.ENV_VAR, "nameless_kit")
    with pytest.raises(PrimerError, match=r"is not an env kit .*fails to give.*name"):
        kit_for("CartPole-v1")
    (tmp_path / "mute_kit.py").write_text(
        "class Mute(Exception):\n    def __str__(self):\n        raise RuntimeError('s')\nraise Mute()\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(reg, "_loaded", None)
    monkeypatch.setenv(reg.ENV_VAR, "mute_kit")
    with pytest.raises(PrimerError, match=re.escape("Mute: its message cannot be shown")):
        kit_for("CartPole-v1")

    class NoBool:
        def __bool__(self) -> bool:
            raise RuntimeError("nobool")

    class Vague(GenericKit):
        name = "vague"

        def handles(self, env_id: str) -> bool:
            return NoBool()  # type: ignore[return-value]

    class Loud(str):
        def __format__(self, spec: str) -> str:
            raise RuntimeError("loud")

    class Shouts(GenericKit):
        name = "shouts"
        success_name = Loud("landing")

        def handles(self, env_id: str) -> bool:
            return env_id == "CartPole-v1"

    module = types.ModuleType("odd_kit2")
    monkeypatch.setitem(sys.modules, "odd_kit2", module)
    monkeypatch.setenv(reg.ENV_VAR, "odd_kit2")
    module.KIT = Vague  # type: ignore[attr-defined]
    monkeypatch.setattr(reg, "_loaded", None)
    with pytest.raises(PrimerError, match=re.escape("'vague': handles() answered out of the kit protocol")):
        kit_for("CartPole-v1")
    module.KIT = Shouts  # type: ignore[attr-defined]
    monkeypatch.setattr(reg, "_loaded", None)
    words = kit_for("CartPole-v1").success_name
    assert type(words) is str and f"{words}" == "landing"
    (tmp_path / "base_kit.py").write_text("class Odd(BaseException):\n    pass\nraise Odd('deep')\n")
    monkeypatch.setattr(reg, "_loaded", None)
    monkeypatch.setenv(reg.ENV_VAR, "base_kit")
    with pytest.raises(PrimerError, match=re.escape("Odd: deep")):
        kit_for("CartPole-v1")


def test_a_kit_method_that_fails_or_exits_is_one_line_naming_it(
    fresh_registry: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """A user's kit whose success() has a bug, and one that calls sys.exit at import: a
    PrimerError each, never a traceback nor another exit code."""

    class Claims(BoxKit):
        name = "claims"

        def success(self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]) -> bool:
            return bool(info["succ"])

    envkits.register_kit(Claims())
    kit = kit_for("MountainCar-v0")
    with pytest.raises(
        PrimerError, match=re.escape("the env kit 'claims': success() failed (KeyError: 'succ')")
    ):
        kit.success(None, None, 0.0, True, {})
    assert kit.name == "claims" and kit.success_name == "goal"
    (tmp_path / "exiting_kit.py").write_text("import sys\nsys.exit(5)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(reg, "_loaded", None)
    monkeypatch.setenv(reg.ENV_VAR, "exiting_kit")
    with pytest.raises(PrimerError, match=re.escape("SystemExit: 5")):
        kit_for("CartPole-v1")


class Misanswers(GenericKit):
    """A kit whose every method answers with a value of the wrong type, as `bad` says."""

    name = "misanswers"

    def __init__(self, bad: str) -> None:
        self.bad = bad

    def handles(self, env_id: str) -> bool:
        return env_id == "CartPole-v1"

    def focus(self, obs: Any) -> Any:
        return {"str": "xy", "nan": (float("nan"), 1.0), "big": (10**400, 0)}.get(self.bad)

    def controllers(self) -> Any:
        fails = {"land": lambda env, obs: 1 / 0}  # callable, and failing when called
        return {"str": "garbage", "list": [1, 2], "none": {"land": None}, "nan": fails}.get(self.bad, {})

    def task_ppo(self) -> Any:
        return {"str": "nonsense", "list": [("n_envs", 2)]}.get(self.bad, {})

    def case_study(self) -> Any:
        return {"str": "study", "list": [1]}.get(self.bad)

    def thumbnailer(self, width: int) -> Any:
        class NoDraw:
            needs_render_mode = True

        class Flat:
            needs_render_mode = False

            def draw(self, env: Any, action: Any) -> Any:
                return np.zeros((3,), dtype=object)

        return {"str": "thumb", "list": NoDraw(), "none": Flat()}.get(self.bad)

    def action_name(self, action: int) -> Any:
        return {"str": 5, "list": [1]}.get(self.bad)

    def wrap(self, env: Any) -> Any:
        return {"str": "env"}.get(self.bad, env)


@pytest.mark.parametrize("bad", ["str", "list", "none", "nan", "big"])
def test_a_kit_answering_out_of_its_protocol_is_refused_in_one_line(fresh_registry: None, bad: str) -> None:
    """Each method's answer is checked against the protocol's type where the kit gives it: a
    one-line PrimerError naming the kit and the method, never a traceback later, in Primer."""
    envkits.register_kit(Misanswers(bad))
    kit = kit_for("CartPole-v1")
    calls = {
        "focus": lambda: kit.focus(np.zeros(4)),
        "controllers": kit.controllers,
        "task_ppo": kit.task_ppo,
        "case_study": kit.case_study,
        "thumbnailer": lambda: kit.thumbnailer(240),
        "action_name": lambda: kit.action_name(0),
        "wrap": lambda: make_env("CartPole-v1", {}),
    }
    refused = []
    for method, call in calls.items():
        try:
            answer = call()
        except PrimerError as exc:
            assert str(exc).startswith(f"the env kit 'misanswers': {method}()"), exc
            assert "\n" not in str(exc)
            refused.append(method)
            continue
        if method == "thumbnailer" and answer is not None:  # its pictures are checked as drawn
            with pytest.raises(
                PrimerError, match=re.escape("'misanswers': its thumbnailer's draw() answered out of")
            ):
                answer.draw(None, None)
            refused.append(method)
        if method == "controllers" and answer:
            with pytest.raises(
                PrimerError, match=re.escape("'misanswers': its controller 'land' failed (ZeroDivision")
            ):
                answer["land"](None, None)
    expected = {
        "str": set(calls),
        "list": {"controllers", "task_ppo", "case_study", "thumbnailer", "action_name"},
        "none": {"controllers", "thumbnailer"},
        "nan": {"focus"},
        "big": {"focus"},
    }[bad]
    assert set(refused) == expected


def test_a_kit_that_cannot_tell_success_says_so(fresh_registry: None) -> None:
    """`success()` answering None (cannot tell) stays None: no success rate, not a failure."""

    class Unsure(BoxKit):
        name = "unsure"

        def success(self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]) -> Any:
            return None if info.get("unsure") else np.bool_(True)

    envkits.register_kit(Unsure())
    kit = kit_for("MountainCar-v0")
    assert kit.success(None, None, 0.0, True, {"unsure": 1}) is None
    assert kit.success(None, None, 0.0, True, {}) is True


@pytest.mark.parametrize("answer", ["no", float("nan"), 2, [], "False"])
def test_a_success_that_is_no_yes_or_no_is_refused_not_counted(fresh_registry: None, answer: Any) -> None:
    """`bool("no")` is True: an answer of another type would count as a success."""

    class Says(BoxKit):
        name = "says"

        def success(self, env: Any, obs: Any, reward: float, terminated: bool, info: dict[str, Any]) -> Any:
            return answer

    envkits.register_kit(Says())
    with pytest.raises(PrimerError, match=re.escape("'says': success() answered out of the kit protocol")):
        kit_for("MountainCar-v0").success(None, None, 0.0, True, {})


def test_an_entry_point_kit(fresh_registry: None, monkeypatch: pytest.MonkeyPatch) -> None:
    class EP:
        name, value = "mybox", "somewhere:BoxKit"

        def load(self) -> type:
            return BoxKit

    monkeypatch.setattr(reg, "entry_points", lambda group: [EP()] if group == reg.ENTRY_POINT_GROUP else [])
    assert kit_for("MountainCar-v0").success_past == "reached"


def test_continuous_lunarlander_draws_its_engines() -> None:
    kit = kit_for("LunarLander-v3")
    env = make_env("LunarLander-v3", {"continuous": True})
    env.reset(seed=0)
    th = kit.thumbnailer(120)
    assert th is not None
    quiet = th.draw(env, np.zeros(2, np.float32))
    firing = th.draw(env, np.array([1.0, 0.0], np.float32))
    assert quiet.shape == firing.shape and not np.array_equal(quiet, firing)
    env.close()


def test_the_readme_kit_example_works(
    fresh_registry: None, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    code = readme.split("```python\n", 1)[1].split("```", 1)[0]
    (tmp_path / "mykits.py").write_text(code, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv(reg.ENV_VAR, "mykits")
    kit = kit_for("MountainCar-v0")
    assert (kit.name, kit.success_name) == ("mountaincar", "summit")
    assert kit.success(None, None, -1.0, True, {}) is True


@pytest.mark.parametrize("env_id", ["MiniGrid-DoorKey-5x5-v0", "MiniGrid-DoorKey-8x8-v0"])
def test_the_minigrid_planner_reaches_the_goal(env_id: str) -> None:
    from core.envs.kits.minigrid import planner

    kit, env = kit_for(env_id), make_env(env_id)
    reached = 0
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        while True:
            obs, r, term, trunc, info = env.step(planner(env, obs))
            if term or trunc:
                break
        reached += bool(kit.success(env, obs, float(r), bool(term), info))
    assert reached == 20
    assert obs.shape == env.observation_space.shape and env.observation_space.contains(obs)


@pytest.mark.parametrize("study", ["doorkey", "doorkey-8x8", "doorkey-8x8-curriculum"])
def test_each_doorkey_study_has_presets_that_read_its_grid(study: str) -> None:
    """The goals' predicates hold exactly where the planner holds the key, opens the door and
    stands on the goal square."""
    from core.envs.kits.minigrid import planner
    from core.store.presets import load_preset
    from core.study.casestudy import find_study

    s = find_study(study)
    key, opened, goal = (load_preset(f"{s.presets}:{g}") for g in ("key", "open", "goal"))
    assert set(s.goals) <= {"key", "open", "goal"}
    env = make_env(s.env_id)
    obs, _ = env.reset(seed=3)
    seen = {"key": False, "open": False, "goal": False}
    for _ in range(200):
        u = env.unwrapped
        door = any(c is not None and c.type == "door" and c.is_open for c in u.grid.grid)
        holding = u.carrying is not None and u.carrying.type == "key"
        there = u.grid.get(*u.agent_pos) is not None and u.grid.get(*u.agent_pos).type == "goal"
        assert bool(key.holds(obs[None])[0]) == holding and bool(opened.holds(obs[None])[0]) == door
        assert bool(goal.holds(obs[None])[0]) == there
        seen["key"] |= holding
        seen["open"] |= door
        seen["goal"] |= there
        obs, _, term, trunc, _ = env.step(planner(env, obs))
        if term or trunc:
            u = env.unwrapped
            seen["goal"] |= bool(goal.holds(obs[None])[0]) and u.grid.get(*u.agent_pos).type == "goal"
            break
    assert seen == {"key": True, "open": True, "goal": True}


def _code_tokens(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every name and string in `path` that is code: docstrings and comments,
    which may say where a default or a figure came from, are left out."""
    import ast
    import tokenize

    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = {
        node.body[0].value.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef)
        and node.body
        and isinstance(node.body[0], ast.Expr)
        and isinstance(node.body[0].value, ast.Constant)
        and isinstance(node.body[0].value.value, str)
    }
    docs |= {  # attribute docstrings: a string statement after an assignment
        node.value.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Expr)
        and isinstance(node.value, ast.Constant)
        and isinstance(node.value.value, str)
    }
    with path.open("rb") as fh:
        return [
            (tok.start[0], tok.string)
            for tok in tokenize.tokenize(fh.readline)
            if tok.type in (tokenize.NAME, tokenize.STRING) and tok.start[0] not in docs
        ]


def test_no_code_outside_the_lunarlander_kit_names_it() -> None:
    root = Path(__file__).resolve().parents[2]
    allowed = {root / "core" / "envs" / "kits" / "lunarlander.py"}
    named = [
        f"{p.relative_to(root).as_posix()}:{line}: {text[:60]}"
        for folder in ("core", "tui")
        for p in sorted((root / folder).rglob("*.py"))
        if p not in allowed
        for line, text in _code_tokens(p)
        if "lunar" in text.lower()
    ]
    assert named == [], "\n".join(named)


def test_an_observation_no_network_can_take_says_what_to_do_and_a_kit_can_flatten_it(
    fresh_registry: None,
) -> None:
    from gymnasium.wrappers import FlattenObservation

    from core.envs.env import validate_env

    with pytest.raises(PrimerError, match=r"Give the env a kit whose wrap\(\) turns its observations"):
        validate_env("Blackjack-v1")

    class Blackjack(GenericKit):
        name = "blackjack"

        def handles(self, env_id: str) -> bool:
            return env_id.startswith("Blackjack")

        def wrap(self, env: Any) -> Any:
            return FlattenObservation(env)

    envkits.register_kit(Blackjack())
    info = validate_env("Blackjack-v1")
    assert info.obs_shape == (45,) and info.action_kind == "discrete"


class Wider(GenericKit):
    """CartPole's kit changed to show one number more."""

    prefixes = ("CartPole",)

    def wrap(self, env: Any) -> Any:
        import gymnasium as gym

        space = gym.spaces.Box(-np.inf, np.inf, (5,), np.float32)
        return gym.wrappers.TransformObservation(env, lambda o: np.append(o, 0.0).astype(np.float32), space)


def test_a_primitive_trained_before_its_kit_changed_the_observation_is_refused(
    fresh_registry: None, tmp_path: Path
) -> None:
    from stable_baselines3 import PPO

    from core.learn.primitive_config import ClonedConfig, CloningRun
    from core.learn.primitives import load_policy, register_primitive
    from core.store.workspace import Workspace

    ws = Workspace.create(tmp_path / "ws", "CartPole-v1")
    model = PPO("MlpPolicy", make_env("CartPole-v1"), n_steps=64, batch_size=64)
    made = ClonedConfig(CloningRun(epochs=0, seed=0, steps=0, demonstrations=0))
    register_primitive(ws, model, "p", "bc", None, None, None, made, 0, 0.0)
    load_policy(ws, "p")

    envkits.register_kit(Wider())
    with pytest.raises(
        PrimerError, match=r"trained on observations \(4,\).*now gives \(5,\).*train it again"
    ):
        load_policy(ws, "p")
    ws.close()


def test_episodes_recorded_before_their_kit_changed_the_observation_are_named_not_used(
    fresh_registry: None, tmp_path: Path
) -> None:
    """A kit that shows more than it did: recording more, fitting a discriminator on the old
    labelled frames, and `doctor` each say the kit changed what it shows, in one line."""

    from core.cli.doctor import doctor
    from core.learn.discriminator import DiscriminatorConfig, train_discriminator
    from core.store.episodes import check_settings_hold, record
    from core.store.goals import add_goal
    from core.store.labels import set_labels
    from core.store.workspace import Workspace

    ws = Workspace.create(tmp_path / "ws", "CartPole-v1")
    record(ws, 2, seed=0)
    add_goal(ws, "up", "obs")
    set_labels(ws, "up", 1, list(range(0, 10)), True)
    set_labels(ws, "up", 2, list(range(0, 10)), False)

    envkits.register_kit(Wider())
    said = r"episode 1 holds observations of 4 numbers, but CartPole-v1 now gives 5: its env kit changed"
    with pytest.raises(PrimerError, match=said):
        check_settings_hold(ws)
    with pytest.raises(PrimerError, match=said):
        train_discriminator(ws, "up", DiscriminatorConfig(max_epochs=2))
    ws.close()
    problems = [f.problem for f in doctor(tmp_path / "ws").problems]
    assert any("its env kit changed what it shows" in p and "outside Primer" not in p for p in problems), (
        problems
    )


def test_a_judge_that_looks_ahead_by_steps_is_blind_to_the_steps_already_taken(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """MiniGrid pays less the later the goal is reached, so the planner's return from a segment's
    end also counts the steps before it; the 8x8 judge counts only the planner's steps to go."""
    from core.envs.kits.minigrid import LEFT, planner
    from core.feedback.learner_judge import make_teacher
    from core.store.comparisons import Segment
    from core.store.workspace import Workspace

    env_id = "MiniGrid-DoorKey-8x8-v0"
    env = make_env(env_id)
    obs, _ = env.reset(seed=0)
    path = []
    for _ in range(10):
        path.append(planner(env, obs))
        obs, *_ = env.step(path[-1])

    def segment(prefix: list[int], actions: list[int]) -> Segment:
        return Segment(
            env_id, 0, np.asarray(prefix, np.int64), np.asarray(actions, np.int64), np.zeros((6, 1)),
            np.zeros(len(actions)), False, False, "learner",
        )  # fmt: skip

    # Four left turns waste four steps in place; then ten steps of the plan, five in this segment.
    later_but_closer = segment([LEFT] * 4 + path[:5], path[5:10])
    earlier = segment([], path[:5])
    with Workspace.create(tmp_path / "ws", env_id) as ws:
        by_return = make_teacher(ws, {"plan": "minigrid-doorkey-8x8:reach"})
        by_steps = make_teacher(ws, {"plan": "minigrid-doorkey-8x8:judge"})
        assert by_return.value(earlier) > by_return.value(later_but_closer)
        assert by_steps.value(later_but_closer) > by_steps.value(earlier)
        # The plan's bonus over one plus the steps to go: below what reaching the goal is paid.
        assert 0 < by_steps.value(earlier) < 1.0 < by_steps.success_bonus
    from core.feedback import scripted_demonstrator as scripted_demo

    bad = tmp_path / "bad.json"
    plan = {"controller": "minigrid-planner", "look_ahead": "by feel"}
    bad.write_text(json.dumps({"env_id": env_id, "plans": {"p": plan}}))
    monkeypatch.setattr(scripted_demo, "preset_file", lambda file: bad)
    with pytest.raises(PrimerError, match="look_ahead is one of return, steps, not 'by feel'"):
        scripted_demo.load_plan("bad:p")


def test_rendering_writes_nothing_to_the_terminal() -> None:
    """pygame's renderers (CartPole's) must not print SDL's display probing over the app."""
    import os
    import subprocess
    import sys

    code = (
        "from core.envs.env import make_env\n"
        "e = make_env('CartPole-v1', render=True); e.reset(seed=0); e.render(); print('drawn')"
    )
    env = {k: v for k, v in os.environ.items() if not k.startswith(("SDL_", "XDG_"))}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=False)
    assert done.returncode == 0 and done.stdout.strip() == "drawn"
    assert done.stderr == "", done.stderr
