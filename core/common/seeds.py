"""Where every reset seed comes from: one range per use, so that no figure is measured on an
episode anything trained, labelled or chose on.

An episode is fixed by its env and reset seed, so a seed range is a data split. Recordings and
demonstrations (the episodes a person looks at, labels and demonstrates on) draw from `DATA`;
PPO's training envs, the judge's rollouts, DAgger's states, validation and evaluation each have
a range of their own above it. A seed drawn for data never leaves `DATA`, whatever the
workspace already holds, and an explicit seed outside it is refused (`check_data_seeds`):
evaluation episodes played back in the app are stored too, as `eval` episodes, and the next
data seed must not follow them into the evaluation range.
"""

from core.common.errors import Bound, PrimerError

DATA = range(0, 500_000)
"""Recordings and demonstrations."""
TRAIN_SEED_BASE = 500_000
"""PPO's training envs (`TRAIN_SEED_BASE + 1000 * seed`)."""
FEEDBACK_SEED_BASE = 600_000
"""Learner rollouts cut into segments for the scripted judge."""
JUDGE_SEED_BASE = 650_000
"""Rollouts a person judges in the app."""
DAGGER_SEED_BASE = 680_000
"""The states DAgger's expert is asked about."""
VALIDATION_SEED_BASE = 750_000
"""Validation: picking a round, a learner or a candidate."""
EVAL_SEED_BASE = 1_000_000
"""Evaluation: every reported success and hold rate."""
EVALUATION = range(EVAL_SEED_BASE, 10_000_000)
EVAL_EPISODES = Bound(1, 2000, "they run side by side, one env each")
"""Episodes of one evaluation (each on its own seed of `EVALUATION`)."""
ORDINARY_SEED_BASE = 10_000_000
"""Ordinary resets of training envs that also start along demonstrations (drawn at random up)."""

OVERFLOW_SEED_BASE = 2**40
"""Where a derived stream goes on once it would leave its range (see `derived`)."""


def check_data_seeds(first: int, count: int = 1) -> None:
    """Refuse data seeds `first .. first + count - 1` unless all lie in `DATA`."""
    last = first + count - 1
    if first < DATA.start or last >= DATA.stop:
        span = f"{first}" if count == 1 else f"{first}..{last}"
        raise PrimerError(
            f"seed {span} is not a data seed: recordings and demonstrations use seeds "
            f"{DATA.start} to {DATA.stop - 1:,} (seeds from {DATA.stop:,} up are kept for training, "
            f"validation and evaluation, {EVAL_SEED_BASE:,} up for evaluation alone)"
        )


def is_evaluation_seed(seed: int) -> bool:
    return seed in EVALUATION


def derived(base: int, offset: int, stop: int) -> int:
    """Seed `base + offset` of a stream that must stay below `stop` (the next range's start);
    past it, `OVERFLOW_SEED_BASE + offset`, far above every range, so a large PPO seed or round
    never reaches validation or evaluation seeds. Every offset of the figures reported fits."""
    if offset < 0:
        raise PrimerError(f"a seed offset is >= 0, not {offset}")
    return base + offset if base + offset < stop else OVERFLOW_SEED_BASE + offset


def training_seed(seed: int) -> int:
    """First reset seed of PPO seed `seed`'s training envs."""
    return derived(TRAIN_SEED_BASE, 1000 * seed, FEEDBACK_SEED_BASE)


def option_start_seed(seed: int) -> int:
    """First reset seed of the runs of an earlier option whose ends PPO seed `seed` starts from
    (`core.learn.option_starts`): training data, apart from the training envs' own first resets."""
    return derived(TRAIN_SEED_BASE, 1000 * seed + 500, FEEDBACK_SEED_BASE)


def feedback_seed(seed: int, round_: int) -> int:
    """First reset seed of the learner episodes the judge sees after round `round_`."""
    return derived(FEEDBACK_SEED_BASE, 1000 * round_ + 100 * seed, JUDGE_SEED_BASE)


def first_feedback_seed(seed: int) -> int:
    """First reset seed of the episodes judged before any training (the baselines' first
    reward model), apart from every round's."""
    return derived(FEEDBACK_SEED_BASE, 45_000 + seed, JUDGE_SEED_BASE)


def judge_seed(draw: int, per_draw: int) -> int:
    """First reset seed of a person's `draw`-th set of rollouts to judge."""
    return derived(JUDGE_SEED_BASE, draw * per_draw, DAGGER_SEED_BASE)


def dagger_seed(seed: int, round_: int) -> int:
    """First reset seed of the learner episodes DAgger's expert labels in round `round_`."""
    return derived(DAGGER_SEED_BASE, 1000 * seed + 100 * round_, VALIDATION_SEED_BASE)
