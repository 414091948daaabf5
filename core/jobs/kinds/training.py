"""PPO training shared by the kinds that train a primitive: progress reports, checkpoints,
and a run resumed from its checkpoint to the right total."""

import inspect
import json
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from core.common.errors import PrimerError
from core.common.fileio import MAX_JSON_FILE, links_under, odd_under, read_bounded, write_bytes_atomic
from core.common.jsonl import stored_loads
from core.common.numbers import is_int
from core.common.text import shown
from core.jobs.work import WorkContext
from core.learn.policy_store import HYPER_KEYS, hyper_of, load_ppo, save_policy, stored
from core.learn.ppo import PPOConfig, PPORun, ent_coef_at, ppo_kwargs


class PPOProgress(BaseCallback):
    """Reports PPO's steps and rollout metrics after each rollout; checkpoints every `every`
    steps (`None`: never); stops at the next step once a cancel is requested. With `entropy`
    (the settings and the run's total steps) it sets the entropy bonus of each update."""

    def __init__(
        self,
        w: WorkContext,
        every: int | None = None,
        entropy: tuple[PPOConfig, int] | None = None,
        env_steps: int = 0,
    ) -> None:
        super().__init__()
        self.w, self.every, self.entropy = w, every, entropy
        self.rewards: list[float] = []
        self.next_ckpt = 0
        self.learned = 0
        """PPO steps of the rollouts learned from (a cancelled rollout's are not)."""
        self.env_steps = env_steps
        """Env steps so far: one a PPO step, or a policy over primitives' whole run (`run_steps`)."""

    def _on_training_start(self) -> None:
        self.learned = self.num_timesteps
        if self.every:
            self.next_ckpt = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        self.rewards.append(float(np.mean(self.locals["rewards"])))
        self.env_steps += sum(int(info.get("run_steps", 1)) for info in self.locals.get("infos") or ())
        return not self.w.cancel_requested

    def _on_rollout_end(self) -> None:
        buf: list[dict[str, float]] = list(self.model.ep_info_buffer or [])
        metrics: dict[str, Any] = {
            "learned_reward_per_step": float(np.mean(self.rewards)) if self.rewards else 0.0,
            "env_return": float(np.mean([e["r"] for e in buf])) if buf else None,
            "episode_length": float(np.mean([e["l"] for e in buf])) if buf else None,
        }
        self.rewards = []
        self.learned = self.num_timesteps  # PPO's update of this rollout follows at once
        if self.entropy is not None and isinstance(self.model, PPO):  # before this rollout's update
            cfg, total = self.entropy
            self.model.ent_coef = ent_coef_at(cfg, self.num_timesteps, total)
        self.w.progress(self.num_timesteps, **metrics)

    def _on_rollout_start(self) -> None:
        # After the update of the rollout before: a checkpoint counts only steps it learned from.
        every = self.every or 0
        if every > 0 and self.num_timesteps >= self.next_ckpt:
            # Reported to the job's row before a checkpoint is written: a row that no longer
            # names this runner stops it here, and its folder may be another job's now.
            self.w.progress(self.num_timesteps, force=True)
            save_checkpoint(self.model, self.w.dir, self.env_steps)  # type: ignore[arg-type]
            self.w.saved()
            self.next_ckpt += every


def save_checkpoint(model: PPO, ckpt: Path, env_steps: int | None = None) -> None:
    save_policy(model, ckpt, optimizer=True)
    state = {"num_timesteps": int(model.num_timesteps)}
    if env_steps is not None:
        state["env_steps"] = int(env_steps)
    write_bytes_atomic(ckpt / "state.json", json.dumps(state).encode())


def checkpoint_env_steps(ckpt: Path, steps: int) -> int:
    """The env steps a checkpoint of `steps` PPO steps took (written since they were counted;
    before, one a step). Its weights are written first, so a run stopped between the two files
    counts the steps of its checkpoint before: close, not exact."""
    raw = _state(ckpt)
    if raw is None:  # none, or weights without it: one a step, as they were counted before
        return steps
    count = raw.get("env_steps", steps) if isinstance(raw, dict) else None
    if not is_int(count) or not 0 <= count <= 2**62:
        raise PrimerError(
            f"the checkpoint {shown(str(ckpt / 'state.json'))} is damaged: env_steps must be a whole number"
            " from 0 to 2^62"
        )
    return int(count)


def _state(ckpt: Path) -> Any:
    """The checkpoint's `state.json` as JSON (None: there is none yet), or a `PrimerError`."""
    state = ckpt / "state.json"
    if not state.exists():
        return None
    try:
        return stored_loads(read_bounded(state, MAX_JSON_FILE))
    except (OSError, ValueError, RecursionError) as exc:
        raise PrimerError(f"the checkpoint {shown(str(state))} is damaged ({shown(str(exc), 200)})") from exc


def checkpoint_steps(ckpt: Path, total: int) -> int:
    """Steps of the checkpoint in `ckpt` (0 if there is none); a count that is not a whole
    number from 0 to the run's `total` means the file was not written by this job."""
    raw = _state(ckpt)
    if raw is None:
        return 0
    state = ckpt / "state.json"
    steps = raw.get("num_timesteps") if isinstance(raw, dict) else None
    if not is_int(steps) or not 0 <= steps <= total:
        raise PrimerError(
            f"the checkpoint {shown(str(state))} is damaged: "
            f"num_timesteps must be a whole number from 0 to {total}"
        )
    return steps


def check_checkpoints(folder: Path, runs: dict[str, PPORun]) -> None:
    """A job's checkpoints (`JobSpec.checkpoints`) as a resume reads them, weights and all, each
    checked to be its own run's; a `PrimerError` names the first that does not read back."""
    for name, run in runs.items():
        ckpt = folder / name
        if not ckpt.exists() and not ckpt.is_symlink():
            continue  # that run had not checkpointed yet
        # Nothing is read through a link or from a FIFO: the run itself refuses them too.
        odd = [ckpt] if ckpt.is_symlink() or not ckpt.is_dir() else links_under(ckpt) + odd_under(ckpt)
        if odd:
            raise PrimerError(
                f"the checkpoint {shown(str(ckpt))} is damaged: {shown(str(odd[0]))} is not what Primer"
                " writes there (a link, a FIFO, a device, or a file where its folder belongs)"
            )
        steps = checkpoint_steps(ckpt, run.most)
        checkpoint_env_steps(ckpt, steps)
        if steps and not stored(ckpt):
            raise PrimerError(
                f"the checkpoint {shown(str(ckpt))} is damaged: it counts {steps} steps but holds no policy"
            )
        if stored(ckpt):
            check_run_of(load_ppo(ckpt), run, ckpt)


def run_settings(cfg: PPOConfig) -> dict[str, Any]:
    """The settings a checkpoint of a run of `cfg` keeps (`hyper_of`), as PPO is made with them:
    the run's own, SB3's defaults for the rest; the entropy bonus is left out, as it changes
    along a run that anneals it."""
    defaults = {
        name: p.default
        for name, p in inspect.signature(PPO.__init__).parameters.items()
        if p.default is not inspect.Parameter.empty
    }
    given = ppo_kwargs(cfg)
    return {key: given.get(key, defaults.get(key)) for key in HYPER_KEYS if key != "ent_coef"}


def check_run_of(model: PPO, run: PPORun, ckpt: Path) -> int:
    """`model`, read from `ckpt`, is a checkpoint of `run`: trained with its settings (a resume
    goes on with what the checkpoint holds), and with as many updates as its steps make (the
    count is not covered by the weights' checksum). Returns the steps it learned from: whole
    rollouts (one cancelled part way through, as they were once saved, counted its part)."""
    where = f"the checkpoint {shown(str(ckpt))}"
    want = run_settings(run.cfg)
    stored = hyper_of(model)
    for key, value in want.items():
        got = stored.get(key)
        if got != value:
            raise PrimerError(
                f"{where} is not this run's: it was trained with {key} {shown(repr(got), 40)}, the run"
                f" has {value!r} (another run's policy copied there, or its settings edited)"
            )
    rollout = run.cfg.n_steps * run.cfg.n_envs
    rollouts = int(model.num_timesteps) // rollout
    updates = int(model._n_updates)
    # PPO without a KL target (Primer sets none) makes one update an epoch of every rollout; one
    # rollout fewer: a checkpoint written before its last rollout's update, as they once were.
    if updates not in (rollouts * run.cfg.n_epochs, (rollouts - 1) * run.cfg.n_epochs):
        raise PrimerError(
            f"{where} is damaged: it counts {int(model.num_timesteps):,} steps ({rollouts:,} rollouts of"
            f" {rollout:,}) and {updates:,} updates, where each rollout makes {run.cfg.n_epochs}"
            " (its counts edited, or another run's)"
        )
    return rollouts * rollout


def train_ppo(w: WorkContext, venv: Any, cfg: PPOConfig, total: int) -> PPO:
    """One PPO run to `total` steps with its checkpoint in `w.dir`, resumed from it if it holds
    one; a finished or cancelled run leaves its last state there."""
    return train_ppo_counted(w, venv, cfg, total)[0]


def train_ppo_counted(w: WorkContext, venv: Any, cfg: PPOConfig, total: int) -> tuple[PPO, int]:
    """`train_ppo`, and the env steps the run took in all, a resumed one's before it included:
    one a PPO step, or for a policy over primitives each decision's whole run."""
    tb = str(w.logs)
    run = PPORun(cfg, total)
    done = checkpoint_steps(w.dir, run.most)
    # The weights are written before state.json, so their own count is the one to go on, and
    # weights without a state.json (a run stopped between the two files) are gone on from too.
    if done or stored(w.dir):
        model = load_ppo(w.dir, env=venv, tensorboard_log=tb)
        done = check_run_of(model, run, w.dir)
        model.num_timesteps = done
        if done > run.most:
            raise PrimerError(f"the checkpoint in {shown(str(w.dir))} is past this run's {total} steps")
    else:
        model = PPO("MlpPolicy", venv, tensorboard_log=tb, **ppo_kwargs(cfg))
    w.progress(done, force=True)
    progress = PPOProgress(
        w, cfg.checkpoint_every, (cfg, total), checkpoint_env_steps(w.dir, done) if done else 0
    )
    if total > done:
        model.learn(
            total_timesteps=total - done,
            callback=progress,
            reset_num_timesteps=done == 0,
            tb_log_name=f"ppo-seed{cfg.seed}",
        )
        # A cancel part way through a rollout: its steps were never learned from, so the
        # checkpoint counts the rollouts learned, and a resume ends where one run would.
        model.num_timesteps = progress.learned
        w.progress(int(model.num_timesteps), force=True)  # still this job's (`_on_rollout_end`)
        # Cancelled or finished: a resumed job picks up from here.
        save_checkpoint(model, w.dir, progress.env_steps)
        w.saved()
    w.progress(int(model.num_timesteps), force=True)
    return model, progress.env_steps
