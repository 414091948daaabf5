"""Bounds of the reward model's and the task primitive's settings, where the command line reads
them without loading torch (each says why it stops there)."""

from core.common.errors import Bound

MEMBERS = Bound(1, 32, "each member is a network fitted, stored and run on every step")
"""Members of a reward model's ensemble."""
ROUNDS = Bound(1, 1000, "each round validates the learner and refits the reward")
"""Rounds of a task primitive's training."""
PAIRS = Bound(0, 100_000, "each pair is a person's answer")
"""Judged or rule pairs a task primitive's job makes a round."""
