"""Env kits: what Primer knows about particular envs (success, pictures, scripted controllers,
PPO settings), one module per env, and the generic kit every other env gets."""

from .base import Controller, EnvKit, GenericKit
from .registry import ENTRY_POINT_GROUP, ENV_VAR, GENERIC, kit_for, known_kits, register_kit

__all__ = [
    "ENTRY_POINT_GROUP",
    "ENV_VAR",
    "GENERIC",
    "Controller",
    "EnvKit",
    "GenericKit",
    "kit_for",
    "known_kits",
    "register_kit",
]
