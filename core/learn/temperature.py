"""A trained policy's action distribution sharpened by a temperature.

PPO ends with a policy still spread over its actions by the entropy bonus: on the plain path
six of eight kept goal primitives held their goal 0.67-0.84 with sampled actions, all eight
0.88-1.00 with their most likely ones (docs/primitives.md, T1). Dividing the logits by a
temperature T < 1 (for a Gaussian policy: its density raised to 1/T, the standard deviation
times sqrt(T)) keeps every most likely action and moves sampled ones toward them: T = 0.5
raised the kept primitives' sampled hold to 0.88-1.00 with their most likely actions
unchanged. The change is made in the policy's own weights, so every reader of the stored
policy, SB3's `predict` of an exported zip included, samples from the sharpened distribution.
"""

import math
from typing import Any

from core.common.errors import PrimerError
from core.common.numbers import is_number

LOWEST, HIGHEST = 0.01, 1.0
"""Temperatures a policy may be sharpened by: at 0.01 sampling is the most likely action in all
but ties; above 1 a policy would be made more random than PPO left it, which no goal wants."""

GOAL_TEMPERATURE = 0.5
"""A goal primitive's policy is sharpened by this by default: on the plain path's 24 candidates
(two seeds) sampled actions held 0.52-0.94 as PPO left them and 0.80-1.00 at 0.5, the most
likely ones unchanged; the eight kept held at least 0.876 both ways (docs/primitives.md, T1)."""


def check_temperature(name: str, value: object, typed: str | None = None) -> float:
    """`value` as a temperature, or a PrimerError naming `name`, the range and what was given
    (`typed`, the text it was read from, if it came from text)."""
    if not is_number(value) or not LOWEST <= float(value) <= HIGHEST:
        given = repr(value) if typed is None else typed
        raise PrimerError(
            f"{name} must be a number from {LOWEST:g} to {HIGHEST:g} (1 keeps the policy as PPO"
            f" left it; lower makes sampled actions closer to the most likely), not {given}"
        )
    return float(value)


def temperature_typed(name: str, text: str) -> float:
    """The temperature written as `text` (a flag's value), refused in its own words."""
    try:
        value = float(text) if text.strip().isascii() and "_" not in text else None
    except ValueError:
        value = None
    return check_temperature(name, value, typed=repr(text))


def sharpen(model: Any, temperature: float) -> Any:
    """`model` (an SB3 PPO) with its action distribution at `temperature`, changed in place.

    Categorical, multi-categorical and Bernoulli policies: the action head's weights and bias
    divided by T, so the logits are; a Gaussian policy: its log standard deviation plus
    log(T) / 2. T = 1 leaves it unchanged."""
    # Imported here so the settings' check above loads without torch (the CLI's listings use it).
    import torch
    from gymnasium import spaces

    t = check_temperature("the policy temperature", temperature)
    if t == 1.0:
        return model
    policy = model.policy
    with torch.no_grad():
        if isinstance(model.action_space, spaces.Box):
            policy.log_std.add_(0.5 * math.log(t))
        elif isinstance(model.action_space, spaces.Discrete | spaces.MultiDiscrete | spaces.MultiBinary):
            policy.action_net.weight.mul_(1.0 / t)
            policy.action_net.bias.mul_(1.0 / t)
        else:
            raise PrimerError(f"a policy with actions {model.action_space} cannot be sharpened")
    return model
