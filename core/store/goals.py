"""Named goal states that frames are labelled against.

A goal is about what the agent sees (`obs`) or also what it does
(`obs+action`, for goals like "engines off"). For an `obs+action` goal only
steps that have an action (all but the last frame) can be labelled.
"""

import json
import re
import time
from dataclasses import dataclass
from typing import Any

from core.common.errors import PrimerError
from core.common.lists import comma_list, index_items, index_ranges
from core.common.text import quoted, shown
from core.store.goal_settings import SUPPORT_OF, check_gamma, check_support_of
from core.store.workspace import Workspace, checked_rows, typed_row

FEATURES = ("obs", "obs+action")
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_.-]{0,63}$")


@dataclass(frozen=True)
class Goal:
    id: int
    name: str
    features: str
    description: str
    preset: str | None
    created_at: float
    ignore: tuple[int, ...] = ()
    """Observation components the goal does not depend on: its discriminator and the labelling
    suggestions do not look at them ("fly left" is the same at any x and height)."""
    absorbing: bool | None = None
    """Whether the goal's primitive values an episode that ends as staying in its last state
    (goals that end episodes, like flying off the side); None: only for obs+action goals."""
    support_of: str | None = None
    """Whose range its discriminator trusts, one of `SUPPORT_OF`; None: every labelled frame's.
    "positives" keeps PPO from frames past the goal's edges that were labelled only as no
    (the sideways goals, labelled on episodes of a primitive that hovers: docs/primitives.md D7)."""
    gamma: float | None = None
    """The discount its primitive's PPO uses; None: PPO's default (0.999). A shorter horizon
    pays for reaching the goal soon (a sideways flight that starts late: docs/primitives.md D7)."""

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "name": self.name,
            "features": self.features,
            "description": self.description,
            "preset": self.preset,
            "created_at": self.created_at,
            "ignore": list(self.ignore),
            "absorbing": self.absorbing,
            "support_of": self.support_of,
            "gamma": self.gamma,
        }

    @property
    def absorbing_end(self) -> bool:
        """The absorbing end its primitive trains with when nothing else is asked for."""
        return default_absorbing(self.features) if self.absorbing is None else self.absorbing

    def settings_text(self) -> str:
        """Its settings in a few words, for tables: `ignores 0,1 · absorbing end`, or `-`."""
        parts = [f"ignores {index_ranges(self.ignore)}"] if self.ignore else []
        if self.absorbing_end:
            parts.append("absorbing end")
        if self.support_of is not None and self.support_of != SUPPORT_OF[0]:
            parts.append(f"support: {self.support_of}")
        if self.gamma is not None:
            parts.append(f"gamma {self.gamma:g}")
        return " · ".join(parts) or "-"


def default_absorbing(features: str) -> bool:
    """An absorbing end unless a goal says otherwise: only for goals about what the agent does
    ("engines off" ends an episode by landing)."""
    return features == "obs+action"


RESERVED = ("import",)  # `primer labels import FILE` reads a file


def check_name(name: str, what: str = "goal") -> str:
    """`name` as a name of a `what` (goal, primitive, reward model): it names files and folders."""
    if name in RESERVED:
        raise PrimerError(f"{name!r} is reserved; pick another {what} name")
    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise PrimerError(
            f"{what} name {shown(repr(name), 80)} must start with a letter and use only letters, digits, "
            "'_', '-' or '.' (at most 64; letters a-z and A-Z: a name is a folder's on every system)"
        )
    return name


def check_text(text: str, what: str, limit: int = 1000) -> str:
    """Free text stored in the workspace and shown in tables: printable, one line."""
    if not isinstance(text, str) or len(text) > limit:
        raise PrimerError(f"{what} must be text of at most {limit} characters")
    if any(not ch.isprintable() for ch in text):
        raise PrimerError(f"{what} must not contain newlines or control characters: {text!r}")
    return text


def add_goal(
    ws: Workspace,
    name: str,
    features: str = "obs",
    description: str = "",
    preset: str | None = None,
    ignore: tuple[int, ...] = (),
    absorbing: bool | None = None,
    support_of: str | None = None,
    gamma: float | None = None,
) -> Goal:
    check_name(name)
    check_text(description, "the description")
    if features not in FEATURES:
        raise PrimerError(f"--features must be one of {', '.join(FEATURES)}, not {features!r}")
    ignore = check_ignore(ignore, obs_width(ws)) if ignore else ()
    _check_absorbing(absorbing)
    check_support_of(support_of)
    check_gamma(gamma)
    with ws.transaction() as db:
        if db.execute("SELECT 1 FROM goals WHERE name = ?", (name,)).fetchone():
            raise PrimerError(f"goal {name!r} already exists")
        db.execute(
            "INSERT INTO goals (name, features, description, preset, created_at, ignored, absorbing,"
            " support_of, gamma) VALUES (?,?,?,?,?,?,?,?,?)",
            (
                name,
                features,
                description,
                preset,
                time.time(),
                json.dumps(list(ignore)),
                _flag(absorbing),
                support_of,
                gamma,
            ),
        )
    return get_goal(ws, name)


def add_goal_from_preset(
    ws: Workspace,
    name: str,
    preset_name: str,
    features: str | None = None,
    description: str | None = None,
    ignore: tuple[int, ...] | None = None,
    absorbing: bool | None = None,
    support_of: str | None = None,
    gamma: float | None = None,
) -> Goal:
    """A goal with a preset's features, description and settings, each unless given (what
    `primer goal add`, the goal picker and the case study make)."""
    from core.store.presets import load_preset

    preset = load_preset(preset_name)
    if preset.env_id and preset.env_id != ws.env_id:
        raise PrimerError(f"preset {preset_name} is for {preset.env_id}, this workspace is {ws.env_id}")
    return add_goal(
        ws,
        name,
        preset.features if features is None else features,
        preset.description if description is None else description,
        preset=preset.name,
        ignore=preset.ignore if ignore is None else ignore,
        absorbing=preset.absorbing if absorbing is None else absorbing,
        support_of=preset.support_of if support_of is None else support_of,
        gamma=preset.gamma if gamma is None else gamma,
    )


_UNSET: Any = object()


def set_goal_settings(
    ws: Workspace,
    name: str,
    ignore: tuple[int, ...] = _UNSET,
    absorbing: bool | None = _UNSET,
    support_of: str | None = _UNSET,
    gamma: float | None = _UNSET,
) -> Goal:
    """Change what a goal ignores, whose range its discriminator trusts, or how its primitive
    values an ending and discounts; the goal's labels are kept, and the next discriminator or
    primitive trained uses the new settings (None: the default). A setting stored damaged is
    set too; one it leaves as it is must read back sound, or nothing is written."""
    goal_id = _goal_id(ws, name)
    if ignore is not _UNSET:
        ignore = check_ignore(ignore, obs_width(ws)) if ignore else ()
    if absorbing is not _UNSET:
        _check_absorbing(absorbing)
    if support_of is not _UNSET:
        check_support_of(support_of)
    if gamma is not _UNSET:
        check_gamma(gamma)
    _check_the_rest(ws, goal_id, ignore is _UNSET, support_of is _UNSET, gamma is _UNSET)
    with ws.transaction() as db:
        if ignore is not _UNSET:
            db.execute("UPDATE goals SET ignored = ? WHERE id = ?", (json.dumps(list(ignore)), goal_id))
        if absorbing is not _UNSET:
            db.execute("UPDATE goals SET absorbing = ? WHERE id = ?", (_flag(absorbing), goal_id))
        if support_of is not _UNSET:
            db.execute("UPDATE goals SET support_of = ? WHERE id = ?", (support_of, goal_id))
        if gamma is not _UNSET:
            db.execute("UPDATE goals SET gamma = ? WHERE id = ?", (gamma, goal_id))
    return get_goal(ws, name)


def _check_the_rest(ws: Workspace, goal_id: int, ignore: bool, support_of: bool, gamma: bool) -> None:
    """The stored settings a change leaves as they are (True: left) read back sound, before
    anything is written: a change saved and then refused for another setting's damage would
    say it failed when it did not."""
    row = ws.query("SELECT name, ignored, support_of, gamma FROM goals WHERE id = ?", (goal_id,))[0]
    name = str(row["name"])
    if ignore:
        _ignore_in_env(ws, name, _stored_ignore(row["ignored"], name))
    if support_of:
        _stored_support(row["support_of"], name)
    if gamma:
        _stored_gamma(row["gamma"], name)


def _goal_id(ws: Workspace, name: str) -> int:
    """The row id of goal `name` (its other cells unread: they may be what is being mended)."""
    rows = ws.query("SELECT id FROM goals WHERE name = ?", (name,))
    if not rows or not isinstance(rows[0]["id"], int):
        return get_goal(ws, name).id  # says what there is instead
    return int(rows[0]["id"])


def obs_width(ws: Workspace) -> int:
    from core.envs.env import validate_env

    shape = validate_env(ws.env_id, ws.env_kwargs).obs_shape
    return int(shape[0]) if len(shape) == 1 else 0


def check_ignore(ignore: Any, width: int) -> tuple[int, ...]:
    """Observation indices, each in 0..width-1, sorted and without repeats."""
    if not isinstance(ignore, list | tuple) or any(
        isinstance(i, bool) or not isinstance(i, int) for i in ignore
    ):
        raise PrimerError(f"ignored components must be a list of observation indices, not {ignore!r}")
    if any(not 0 <= i < width for i in ignore):
        raise PrimerError(
            f"ignored components must be observation indices in 0..{width - 1}, not"
            f" {shown(index_ranges(list(ignore)), 80)}"
            if width
            else "this env's observations are not a flat vector; a goal cannot ignore components of it"
        )
    if ignore and len(set(ignore)) >= width:
        raise PrimerError("a goal cannot ignore every observation component")
    return tuple(sorted(set(ignore)))


MAX_COMPONENTS = 4096
"""Components of the largest observation Primer takes."""


def parse_ignore(text: str, width: int) -> tuple[int, ...]:
    """`0,1` or `0-191,193` (or `none`, or empty) as checked observation indices."""
    text = text.strip()
    if not text or text.lower() == "none":
        return ()
    what = "the ignored components"
    indices = index_items(comma_list(text, what), width or MAX_COMPONENTS, what)
    return check_ignore(tuple(indices), width)


def goal_ignore(ws: Workspace, goal_name: str) -> tuple[int, ...]:
    """Observation components the goal ignores (its own setting, which its discriminators train
    with; a workspace made before goals had settings took its latest discriminator's), checked
    against the env's observation: a list edited in the database may name components it lacks
    or every one of them."""
    return _ignore_in_env(ws, goal_name, get_goal(ws, goal_name).ignore)


def _ignore_in_env(ws: Workspace, goal_name: str, ignore: tuple[int, ...]) -> tuple[int, ...]:
    try:
        return check_ignore(ignore, obs_width(ws)) if ignore else ()
    except PrimerError:
        raise PrimerError(
            _damaged_setting(goal_name, "list of ignored components", index_ranges(ignore), "--ignore none")
        ) from None


def _check_absorbing(absorbing: Any) -> None:
    if absorbing is not None and not isinstance(absorbing, bool):
        raise PrimerError(f"absorbing must be true, false or unset, not {absorbing!r}")


def _flag(value: bool | None) -> int | None:
    return None if value is None else int(value)


def _stored_ignore(raw: Any, name: str) -> tuple[int, ...]:
    """The stored list, checked: a workspace file may have been edited."""
    try:
        value = json.loads(raw)
    except (TypeError, ValueError, RecursionError):
        value = None
    if (
        not isinstance(value, list)
        or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < MAX_COMPONENTS for i in value)
        or len(set(value)) != len(value)
    ):
        raise PrimerError(_damaged_setting(name, "list of ignored components", raw, "--ignore none"))
    return tuple(value)


def _goal(row: Any) -> Goal:
    return typed_row(row, _goal_of, f"goal {quoted(str(row['name']), 80)}")


def _goal_of(row: Any) -> Goal:
    try:  # it names folders of the workspace: a name Primer would not give could lead out of them
        check_name(row["name"])
    except PrimerError:
        raise PrimerError(
            f"goal {quoted(str(row['name']), 80)}: its name is not one Primer gives a goal, and it"
            " names folders (changed outside Primer; `primer doctor` names it)"
        ) from None
    return Goal(
        id=int(row["id"]),
        name=row["name"],
        features=row["features"],
        description=row["description"],
        preset=row["preset"],
        created_at=float(row["created_at"]),
        ignore=_stored_ignore(row["ignored"], row["name"]),
        absorbing=None if row["absorbing"] is None else bool(row["absorbing"]),
        support_of=_stored_support(row["support_of"], row["name"]),
        gamma=_stored_gamma(row["gamma"], row["name"]),
    )


def _stored_support(raw: Any, name: str) -> str | None:
    if raw is not None and raw not in SUPPORT_OF:
        raise PrimerError(_damaged_setting(name, "support", raw, "--support-of default"))
    return raw if raw is None else str(raw)


def _stored_gamma(raw: Any, name: str) -> float | None:
    try:
        check_gamma(raw)
    except PrimerError:
        raise PrimerError(_damaged_setting(name, "gamma", raw, "--gamma default")) from None
    return None if raw is None else float(raw)


def _damaged_setting(name: str, what: str, raw: Any, reset: str) -> str:
    return (
        f"goal {name!r} has a damaged {what} in primer.sqlite ({shown(repr(raw), 40)}): set it with"
        f" `primer goal set {name} {reset}` (`primer doctor` checks the workspace)"
    )


def get_goal(ws: Workspace, name: str) -> Goal:
    rows = ws.query("SELECT * FROM goals WHERE name = ?", (name,))
    if not rows:
        names = [g.name for g in list_goals(ws, [])]
        known = ", ".join(names) if names else "none yet"
        try:  # the command to make it, where it is a name a goal can have
            check_name(str(name))
            advice = f"; add it with `primer goal add {name}`"
        except PrimerError:
            advice = ""
        raise PrimerError(f"no goal '{shown(str(name), 80)}' (goals: {known}){advice}")
    return _goal(rows[0])


def latest_discriminator(ws: Workspace, name: str) -> tuple[int, int] | None:
    """The row id and version of the goal's latest discriminator (its row only, none of its
    files), None when it has none."""
    rows = ws.query(
        "SELECT d.id, d.version FROM discriminators d JOIN goals g ON g.id = d.goal_id"
        " WHERE g.name = ? ORDER BY d.version DESC LIMIT 1",
        (name,),
    )
    if not rows:
        return None
    ident, version = rows[0]["id"], rows[0]["version"]
    if not (isinstance(ident, int) and isinstance(version, int)):
        raise PrimerError(f"goal {name!r}'s latest discriminator row is damaged: `primer doctor` names it")
    return ident, version


def list_goals(ws: Workspace, problems: list[str] | None = None) -> list[Goal]:
    """Every goal, oldest first. A damaged row is an error, or with `problems` it is left out and
    what is wrong with it appended there (one bad row hides no other)."""
    return checked_rows(ws.query("SELECT * FROM goals ORDER BY id"), _goal, problems)


def set_preset(ws: Workspace, goal: Goal, preset: str) -> Goal:
    with ws.transaction() as db:
        db.execute("UPDATE goals SET preset = ? WHERE id = ?", (preset, goal.id))
    return get_goal(ws, goal.name)


def labelable_steps(goal: Goal, length: int) -> range:
    """Steps of an episode of `length` actions that can carry a label for `goal`."""
    return range(length) if goal.features == "obs+action" else range(length + 1)


LAST_GOAL = "last_goal"  # the meta key of the goal a person last worked on


def remember_goal(ws: Workspace, name: str) -> None:
    """Keep the goal a person picked, so the next start opens with it."""
    get_goal(ws, name)
    with ws.transaction() as db:
        db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)", (LAST_GOAL, name))


def remembered_goal(ws: Workspace) -> str | None:
    """The goal last picked, if it still exists."""
    rows = ws.query("SELECT value FROM meta WHERE key = ?", (LAST_GOAL,))
    if not rows:
        return None
    name = str(rows[0]["value"])
    return name if any(g.name == name for g in list_goals(ws, [])) else None
