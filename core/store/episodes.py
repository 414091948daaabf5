"""Recorded episodes: rollouts, their storage, listing and export (import: `core.store.episode_import`).

An episode is stored as its reset seed and action sequence (enough to replay it
exactly) plus observations and rewards (so nothing has to be replayed to train).
Arrays go to one compressed .npz per episode, metadata to one SQLite row; the
row is written only after the file is complete, in its own transaction, so a
crash loses at most the episode being recorded.
"""

import math
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from gymnasium import spaces

from core.common.errors import Bound, PrimerError
from core.common.fileio import check_output
from core.common.seeds import DATA, EVALUATION, check_data_seeds
from core.common.text import shown
from core.envs.checked import MAX_EPISODE_STEPS
from core.envs.env import make_env, usable_env, validate_env
from core.store.workspace import Workspace, checked_rows, read_npz, typed_row, write_npz_atomic


@dataclass(frozen=True)
class EpisodeInfo:
    """One row of the episode table."""

    id: int
    uid: str
    env_id: str
    seed: int
    policy_seed: int | None
    length: int
    ret: float
    terminated: bool
    truncated: bool
    source: str
    policy: str
    created_at: float

    @property
    def is_evaluation(self) -> bool:
        """An episode on an evaluation seed (the app's playback of an evaluation): nothing
        labels, demonstrates or trains on it."""
        return self.source == EVAL_SOURCE or self.seed not in DATA

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "uid": self.uid,
            "env_id": self.env_id,
            "seed": self.seed,
            "length": self.length,
            "return": self.ret,
            "terminated": self.terminated,
            "truncated": self.truncated,
            "source": self.source,
            "policy": self.policy,
            "created_at": self.created_at,
        }


@dataclass(frozen=True)
class Rollout:
    """The arrays of one episode: T actions, T+1 observations, T rewards."""

    env_id: str
    seed: int
    actions: np.ndarray
    observations: np.ndarray
    rewards: np.ndarray
    terminated: bool
    truncated: bool

    @property
    def length(self) -> int:
        return len(self.actions)


class Policy(Protocol):
    """Anything that picks actions; its RNG must be its own so replays stay exact."""

    name: str

    def reset(self, seed: int) -> None: ...

    def act(self, obs: np.ndarray) -> Any: ...


class RandomPolicy:
    """Uniform random actions from a generator seeded per episode."""

    name = "random"

    def __init__(self, action_space: spaces.Space[Any]) -> None:
        self.space = action_space
        self.rng = np.random.default_rng(0)

    def reset(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def act(self, obs: np.ndarray) -> Any:
        if isinstance(self.space, spaces.Discrete):
            return int(self.space.start + self.rng.integers(int(self.space.n)))
        if isinstance(self.space, spaces.Box):
            low, high = self.space.low, self.space.high
            return self.rng.uniform(low, high).astype(self.space.dtype)
        raise PrimerError(f"random policy cannot sample from {self.space}")

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """One action per row of `obs`, drawn in one call (as batched evaluation asks)."""
        n = len(obs)
        if isinstance(self.space, spaces.Discrete):
            return np.asarray(int(self.space.start) + self.rng.integers(int(self.space.n), size=n))
        if isinstance(self.space, spaces.Box):
            low, high = self.space.low, self.space.high
            return self.rng.uniform(low, high, size=(n, *self.space.shape)).astype(self.space.dtype)
        raise PrimerError(f"random policy cannot sample from {self.space}")


def policy_seed_for(seed: int) -> int:
    """The policy RNG seed paired with an env reset seed (kept apart from it)."""
    return (seed * 2654435761 + 97) % (2**31)


def rollout(
    env_id: str,
    env_kwargs: dict[str, Any],
    policy: Policy,
    seed: int,
    policy_seed: int,
    max_steps: int | None = None,
) -> Rollout:
    env = make_env(env_id, env_kwargs)
    try:
        obs, _ = env.reset(seed=seed)
        policy.reset(policy_seed)
        observations, actions, rewards = [obs], [], []
        terminated = truncated = False
        while not (terminated or truncated):
            action = policy.act(obs)
            obs, reward, terminated, truncated, _ = env.step(action)
            actions.append(action)
            observations.append(obs)
            rewards.append(float(reward))
            if max_steps is not None and len(actions) >= max_steps:
                truncated = truncated or not terminated
                break
        act_dtype = np.int64 if isinstance(env.action_space, spaces.Discrete) else np.float32
        return Rollout(
            env_id=env_id,
            seed=seed,
            actions=np.asarray(actions, dtype=act_dtype),
            observations=np.asarray(observations, dtype=np.float32),
            rewards=np.asarray(rewards, dtype=np.float64),
            terminated=bool(terminated),
            truncated=bool(truncated),
        )
    finally:
        env.close()


class AlreadyStored(PrimerError):
    """The episode is one the workspace holds already (same env, seed and actions)."""

    def __init__(self, episode_id: int) -> None:
        super().__init__(f"the episode is already stored as episode {episode_id}")
        self.episode_id = episode_id


def store_episode(
    ws: Workspace,
    ro: Rollout,
    source: str,
    policy: str,
    policy_seed: int | None,
    unique: bool = False,
) -> EpisodeInfo:
    """Store a rollout as a new episode; with `unique`, raise `AlreadyStored` instead if the
    same one is stored (checked in the write transaction, so two at once store it once)."""
    uid = uuid.uuid4().hex
    rel = f"episodes/{uid}.npz"
    write_npz_atomic(ws.path(rel), rollout_arrays(ro))
    now = time.time()
    with ws.removed_on_failure(rel), ws.transaction() as db:
        if unique:
            for (same,) in db.execute(
                "SELECT id FROM episodes WHERE env_id = ? AND seed = ? AND length = ?",
                (ro.env_id, ro.seed, ro.length),
            ).fetchall():
                if np.array_equal(load_rollout(ws, int(same)).actions, ro.actions):
                    raise AlreadyStored(int(same))
        cur = db.execute(
            "INSERT INTO episodes (uid, env_id, seed, policy_seed, length, return, terminated,"
            " truncated, source, policy, created_at, path) VALUES (?,?,?,?,?,?,?,?,?,?,?,?)",
            (
                uid,
                ro.env_id,
                ro.seed,
                policy_seed,
                ro.length,
                float(ro.rewards.sum()),
                int(ro.terminated),
                int(ro.truncated),
                source,
                policy,
                now,
                rel,
            ),
        )
        episode_id = int(cur.lastrowid or 0)
    return get_episode(ws, episode_id)


def rollout_arrays(ro: Rollout) -> dict[str, np.ndarray]:
    return {
        "env_id": np.asarray(ro.env_id),
        "seed": np.asarray(ro.seed, dtype=np.int64),
        "actions": ro.actions,
        "observations": ro.observations,
        "rewards": ro.rewards,
        "terminated": np.asarray(ro.terminated),
        "truncated": np.asarray(ro.truncated),
    }


MAX_SEED = 2**32 - 1
RECORD_EPISODES = Bound(1, 100_000, "each is stored in the workspace")
EVAL_SOURCE = "eval"
"""Source of the evaluation episodes the app plays back and stores: nothing labels or trains on them."""

_TOP_DATA_SEED = "SELECT MAX(seed) FROM episodes WHERE seed >= ? AND seed < ?"


def _lowest_gap(ws: Workspace, n: int, db: Any = None) -> int:
    """The first of the lowest `n` consecutive data seeds no episode has (read inside the
    transaction `db` where one is open)."""
    query = "SELECT DISTINCT seed FROM episodes WHERE seed >= ? AND seed < ? ORDER BY seed"
    args = (DATA.start, DATA.stop)
    rows = db.execute(query, args).fetchall() if db is not None else ws.query(query, args)
    used = [int(r[0]) for r in rows]
    start = DATA.start
    for s in used:
        if s - start >= n:
            break
        start = max(start, s + 1)
    if start + n > DATA.stop:
        raise PrimerError(
            f"every data seed ({DATA.start} to {DATA.stop - 1:,}) is used; "
            "pass --seed S to record with one again"
        )
    return start


def _claimed_up_to(db: Any) -> int:
    """The `next_seed` mark: data seeds below it are claimed. A mark that is not a data seed's
    count (damaged, or hostile: 5,000 digits) is 0; the episodes themselves say which are used."""
    row = db.execute("SELECT value FROM meta WHERE key = 'next_seed'").fetchone()
    mark = str(row[0]) if row is not None else ""
    return int(mark) if mark.isascii() and mark.isdigit() and len(mark) <= 12 else 0


def claim_seeds(ws: Workspace, start: int, n: int) -> None:
    """Mark the data seeds `start`..`start + n - 1`, chosen by the person, as taken before any
    is recorded: a recording with seeds of its own choosing, started beside this one, reads the
    mark and starts past them (it read "largest stored + 1" and recorded 255 of the same
    episodes, measured)."""
    with ws.transaction() as db:
        if start + n > _claimed_up_to(db):
            db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('next_seed', ?)", (str(start + n),))


def reserve_seeds(ws: Workspace, n: int) -> int:
    """The first of `n` consecutive data seeds no episode has, claimed in one write
    transaction so that recordings running side by side never share a seed."""
    with ws.transaction() as db:
        claimed = _claimed_up_to(db)
        top = db.execute(_TOP_DATA_SEED, (DATA.start, DATA.stop)).fetchone()[0]
        start = max(claimed if claimed < DATA.stop else 0, DATA.start if top is None else int(top) + 1)
        if start + n > DATA.stop:  # past the top: the lowest gap that holds n seeds
            start = _lowest_gap(ws, n, db)
        db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('next_seed', ?)", (str(start + n),))
    return start


def kit_changed(what: str, stored: tuple[int, ...], env_id: str, now: tuple[int, ...]) -> PrimerError | None:
    """The error for observations stored of another shape than the env gives now (None: the
    same shape): its env kit changed what it shows, and nothing recorded before can be used with
    what is recorded, trained or labelled now."""
    if tuple(stored) == tuple(now):
        return None
    return PrimerError(
        f"{what} holds observations of {int(np.prod(stored))} numbers, but {env_id} now gives"
        f" {int(np.prod(now))}: {KIT_CHANGED} (an update of Primer or of the kit), so what this"
        " workspace recorded is of another observation; make a new workspace for this env"
    )


KIT_CHANGED = "its env kit changed what it shows"


SETTINGS_CHECK_STEPS = 100
"""Steps of a stored episode replayed before new data is recorded (a few milliseconds)."""


def check_settings_hold(ws: Workspace) -> None:
    """Refuse to record into a workspace whose env settings no longer give its episodes: the
    settings are one row of its database, and one changed by hand (`continuous` set, wind
    turned on) would mix episodes of two envs under every label and model. The first stored
    episode is replayed for its first steps; one that cannot be read is `primer doctor`'s."""
    rows = ws.query("SELECT MIN(id) FROM episodes")
    if not rows or rows[0][0] is None:
        return
    episode = int(rows[0][0])
    try:
        ro = load_rollout(ws, episode)
    except PrimerError:
        return
    shape = validate_env(ws.env_id, ws.env_kwargs).obs_shape
    if changed := kit_changed(f"episode {episode}", ro.observations.shape[1:], ws.env_id, shape):
        raise changed
    why = None
    env = make_env(ws.env_id, ws.env_kwargs)
    try:
        obs, _ = env.reset(seed=int(ro.seed))
        for t, a in enumerate([None, *ro.actions[:SETTINGS_CHECK_STEPS]]):
            if a is not None:
                obs, *_ = env.step(int(a) if a.ndim == 0 and a.dtype.kind in "iu" else a)
            if not np.array_equal(np.asarray(obs, dtype=np.float32), ro.observations[t]):
                why = f"its step {t} differs"
                break
    except PrimerError as exc:
        why = str(exc)
    finally:
        env.close()
    if why is not None:
        raise PrimerError(
            f"the workspace's env settings no longer give its episodes: episode {episode} does not"
            f" replay ({why}); they were changed outside Primer: put them back, or make a new"
            " workspace (`primer doctor` checks every episode)"
        )


def record(
    ws: Workspace,
    episodes: int,
    seed: int | None = None,
    policy: Policy | None = None,
    source: str = "record",
    on_episode: Callable[[EpisodeInfo], None] | None = None,
    already: list[int] | None = None,
) -> list[EpisodeInfo]:
    """Record `episodes` rollouts with consecutive reset seeds, one transaction each. With
    seeds chosen by the caller, an episode the workspace holds already (the same seed, policy
    seed and actions: the same episode) is not stored again; its id goes into `already`."""
    RECORD_EPISODES.check("--episodes", episodes)
    if source == EVAL_SOURCE:
        # The app's evaluation view stores what it plays back, on evaluation seeds only.
        if seed is None or seed not in EVALUATION or seed + episodes - 1 not in EVALUATION:
            raise PrimerError("evaluation episodes are recorded on evaluation seeds only")
    elif seed is not None:
        check_data_seeds(seed, episodes)
    env = usable_env(ws.env_id, ws.env_kwargs)  # the env's settings are checked before a seed is claimed
    check_settings_hold(ws)
    if policy is None:
        policy = RandomPolicy(env.action_space)
    env.close()
    again = seed is not None and source != EVAL_SOURCE  # seeds that may hold episodes already
    if seed is None:
        start = reserve_seeds(ws, episodes)
    else:
        start = seed
        if source != EVAL_SOURCE:  # evaluation seeds are never drawn for data
            claim_seeds(ws, seed, episodes)
    out = []
    for i in range(episodes):
        s = start + i
        ps = policy_seed_for(s)
        ro = rollout(ws.env_id, ws.env_kwargs, policy, s, ps)
        try:
            info = store_episode(ws, ro, source=source, policy=policy.name, policy_seed=ps, unique=again)
        except AlreadyStored as exc:
            if already is not None:
                already.append(exc.episode_id)
            continue
        out.append(info)
        if on_episode:
            on_episode(info)
    return out


_COLUMNS = (
    "id, uid, env_id, seed, policy_seed, length, return, terminated, truncated, source, policy, created_at"
)


MAX_STORED_LENGTH = 10 * MAX_EPISODE_STEPS
"""The longest episode a row may claim: ten times what any recording now runs, so an episode
of an older recording still reads, and a row claiming 2^63 steps is damage, not a loop."""


def _info(row: Any) -> EpisodeInfo:
    return typed_row(row, _info_of, f"episode {row['id']}")


def _own(ws: Workspace, info: EpisodeInfo) -> EpisodeInfo:
    """`info`, of an episode of the workspace's env; one of another (its row, or the env in the
    workspace's settings, changed outside Primer) is damage: its observations fit no model here."""
    if info.env_id != ws.env_id:
        raise PrimerError(
            f"episode {info.id} is of {shown(info.env_id, 80)}, not of the workspace's env"
            f" {shown(ws.env_id, 80)}; run `primer doctor`"
        )
    return info


def _info_of(row: Any) -> EpisodeInfo:
    if not 0 <= int(row["length"]) <= MAX_STORED_LENGTH:
        raise PrimerError(
            f"episode {row['id']}: its length in primer.sqlite ({shown(str(row['length']), 30)}) is not"
            f" from 0 to {MAX_STORED_LENGTH:,} steps; the row was changed outside Primer: run `primer doctor`"
        )
    for column in ("seed", "policy_seed"):
        if row[column] is not None and not 0 <= int(row[column]) <= MAX_SEED:
            raise PrimerError(
                f"episode {row['id']}: its {column} in primer.sqlite ({shown(str(row[column]), 30)}) is not"
                " a 32-bit seed; the row was changed outside Primer: run `primer doctor`"
            )
    for column in ("terminated", "truncated"):
        if row[column] not in (0, 1):
            raise PrimerError(
                f"episode {row['id']}: its {column} in primer.sqlite is not 0 or 1; run `primer doctor`"
            )
    if not math.isfinite(float(row["return"])):
        raise PrimerError(
            f"episode {row['id']}: its return in primer.sqlite is not finite; run `primer doctor`"
        )
    return EpisodeInfo(
        id=int(row["id"]),
        uid=row["uid"],
        env_id=row["env_id"],
        seed=int(row["seed"]),
        policy_seed=None if row["policy_seed"] is None else int(row["policy_seed"]),
        length=int(row["length"]),
        ret=float(row["return"]),
        terminated=bool(row["terminated"]),
        truncated=bool(row["truncated"]),
        source=row["source"],
        policy=row["policy"],
        created_at=float(row["created_at"]),  # shown as "—" where no clock can show it
    )


def list_episodes(ws: Workspace, problems: list[str] | None = None) -> list[EpisodeInfo]:
    """Every episode, oldest first. A damaged row is an error, or with `problems` it is left out
    and what is wrong with it appended there (one bad row hides no other)."""
    rows = ws.query(f"SELECT {_COLUMNS} FROM episodes ORDER BY id")
    return checked_rows(rows, lambda r: _own(ws, _info(r)), problems)


def get_episode(ws: Workspace, episode_id: int) -> EpisodeInfo:
    rows = ws.query(f"SELECT {_COLUMNS} FROM episodes WHERE id = ?", (episode_id,))
    if not rows:
        count = ws.query("SELECT COUNT(*) AS n, MIN(id) AS lo, MAX(id) AS hi FROM episodes")[0]
        n, lo, hi = count["n"], count["lo"], count["hi"]
        if not n:
            known = "none recorded yet"
        elif isinstance(lo, int) and isinstance(hi, int) and hi - lo + 1 == n:
            known = f"ids {lo}..{hi}"
        else:  # ids removed in between: a range would name some that are not there
            known = f"{n:,} episodes, ids from {shown(str(lo), 20)} to {shown(str(hi), 20)} with some gone"
        raise PrimerError(f"no episode {episode_id} in {ws.root} ({known})")
    return _own(ws, _info(rows[0]))


def load_rollout(ws: Workspace, episode_id: int) -> Rollout:
    info = get_episode(ws, episode_id)
    path = ws.path(ws.query("SELECT path FROM episodes WHERE id = ?", (episode_id,))[0]["path"])
    arrays = read_npz(path)
    try:
        ro = Rollout(
            env_id=str(arrays["env_id"]),
            seed=int(arrays["seed"]),
            actions=arrays["actions"],
            observations=arrays["observations"],
            rewards=arrays["rewards"],
            terminated=bool(arrays["terminated"]),
            truncated=bool(arrays["truncated"]),
        )
        # The file must be the episode its row describes (a file cut short is not).
        consistent = (
            ro.seed == info.seed
            and len(ro.actions) == info.length
            and len(ro.observations) == info.length + 1
            and ro.rewards.shape == (info.length,)
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise PrimerError(f"{path} is not a complete episode ({exc}); run `primer doctor`") from None
    if not consistent:
        raise PrimerError(f"{path} does not match episode {episode_id}'s record; run `primer doctor`")
    if ro.env_id != info.env_id:
        raise PrimerError(
            f"{path} is an episode of {shown(ro.env_id, 80)}, not of {shown(info.env_id, 80)} as its row"
            " says; run `primer doctor`"
        )
    return ro


def export_episode(ws: Workspace, episode_id: int, out: Path | str, force: bool = False) -> EpisodeInfo:
    out = check_output(out, force, ws.root)
    info = get_episode(ws, episode_id)
    arrays = rollout_arrays(load_rollout(ws, episode_id))
    arrays["source"] = np.asarray(info.source)
    arrays["policy"] = np.asarray(info.policy)
    write_npz_atomic(Path(out), arrays)
    return info
