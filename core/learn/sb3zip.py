"""Reading an SB3 zip without unpickling any of it.

SB3 keeps a model's settings in the zip's `data` entry as JSON, except for
objects JSON cannot hold (spaces, schedules, classes), which it stores as
base64 cloudpickles that `PPO.load` runs. Here none is ever deserialized: the
spaces are the env's own (checked against the readable description SB3 writes
beside each pickle), the settings are the plain-JSON entries, and the weights
come from the `.pth` entries through torch's weights-only loader (which admits
only tensors and plain containers). As a second line, each pickle's opcodes are
followed on a stack of stand-ins without running them (`globals_of`), and a zip
whose pickles import anything outside gymnasium's spaces, numpy and SB3's own
classes, or do anything that cannot be followed, is refused outright: it was
crafted.
"""

import base64
import binascii
import io
import json
import pickletools
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from gymnasium import spaces

from core.common.errors import PrimerError
from core.common.fileio import check_regular
from core.common.text import shown

MAX_ENTRY = 64 * 2**20
UNREADABLE = (
    zipfile.BadZipFile,
    zipfile.LargeZipFile,
    OSError,
    EOFError,
    ValueError,
    NotImplementedError,
    RuntimeError,
)
"""What zipfile raises for a file that is not a zip it can read (an unknown compression
method and encryption are NotImplementedError and RuntimeError)."""
_SAFE_GLOBALS = frozenset(
    {
        # the spaces and what their pickles rebuild (arrays, dtypes, a seeded space's generator)
        "gymnasium.spaces.box.Box",  # the two kinds `_check_space` reads
        "gymnasium.spaces.discrete.Discrete",
        *(
            f"numpy.{core}.{name}"
            for core in ("core", "_core")
            for name in ("multiarray.scalar", "multiarray._reconstruct", "numeric._frombuffer")
        ),
        "numpy.dtype",
        "numpy.ndarray",
        "numpy.random._pcg64.PCG64",
        "numpy.random._pickle.__bit_generator_ctor",
        "numpy.random._pickle.__generator_ctor",
        "numpy.random.bit_generator.SeedSequence",
        "numpy.random.bit_generator.__pyx_unpickle_SeedSequence",
        # SB3's own classes its PPO zips name
        "stable_baselines3.common.buffers.RolloutBuffer",
        "stable_baselines3.common.policies.ActorCriticPolicy",
        "stable_baselines3.common.policies.ActorCriticCnnPolicy",
        "stable_baselines3.common.utils.ConstantSchedule",
        "stable_baselines3.common.utils.FloatSchedule",
        "stable_baselines3.common.utils.LinearSchedule",
        "collections.OrderedDict",
    }
)
"""Every global an SB3 PPO zip's pickles name, exactly (found by saving models of the space kinds
read here, seeded and not): a module prefix would admit functions that run code
(`numpy.testing`'s exec, `torch.hub.load`), so any other name refuses the zip."""
_PLAIN = {
    "n_steps": int,
    "batch_size": int,
    "n_epochs": int,
    "gamma": float,
    "gae_lambda": float,
    "ent_coef": float,
    "vf_coef": float,
    "max_grad_norm": float,
    "learning_rate": float,
    "normalize_advantage": bool,
}


@dataclass(frozen=True)
class ZipContent:
    hyper: dict[str, Any]
    policy_kwargs: dict[str, Any]
    policy: dict[str, torch.Tensor]
    optimizer: dict[str, Any] | None
    num_timesteps: int
    n_updates: int


def read_zip(path: Path, known: tuple[spaces.Space[Any], spaces.Space[Any]]) -> ZipContent:
    try:
        check_regular(path)
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            if "data" not in names or "policy.pth" not in names:
                raise PrimerError(f"{path} is not an SB3 model zip (no data or policy.pth entry)")
            data = _json(_entry(archive, "data", path), path)
            policy = _tensors(_entry(archive, "policy.pth", path), path, "policy.pth")
            optimizer = None
            if "policy.optimizer.pth" in names:
                optimizer = _tensors(
                    _entry(archive, "policy.optimizer.pth", path), path, "policy.optimizer.pth"
                )
            if "pytorch_variables.pth" in names:  # never used, but a zip that lies there is refused
                _tensors(_entry(archive, "pytorch_variables.pth", path), path, "pytorch_variables.pth")
    except UNREADABLE as exc:
        raise PrimerError(f"{path} is not a readable zip ({exc})") from None
    for key, value in data.items():
        if isinstance(value, dict) and ":serialized:" in value:
            _scan(key, value[":serialized:"], path)
    _check_space(data.get("observation_space"), known[0], "observation", path)
    _check_space(data.get("action_space"), known[1], "action", path)
    hyper: dict[str, Any] = {}
    for key, kind in _PLAIN.items():
        value = data.get(key)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind):
            raise PrimerError(f"{path}: setting {key!r} is missing or not plain JSON")
        hyper[key] = value
    hyper["clip_range"] = _schedule_value(data.get("clip_range"), path, "clip_range")
    seed = data.get("seed")
    hyper["seed"] = seed if isinstance(seed, int) and not isinstance(seed, bool) else None
    kwargs = data.get("policy_kwargs", {})
    if not isinstance(kwargs, dict) or ":serialized:" in kwargs:
        raise PrimerError(f"{path}: its policy settings are not plain JSON; Primer cannot read them")
    return ZipContent(
        hyper=hyper,
        policy_kwargs={k: v for k, v in kwargs.items() if k != "device"},
        policy=policy,
        optimizer=optimizer,
        num_timesteps=_int(data.get("num_timesteps", 0)),
        n_updates=_int(data.get("_n_updates", 0)),
    )


def _entry(archive: zipfile.ZipFile, name: str, path: Path) -> bytes:
    if archive.getinfo(name).file_size > MAX_ENTRY:
        raise PrimerError(f"{path}: entry {name} is too large")
    return archive.read(name)


def _json(raw: bytes, path: Path) -> dict[str, Any]:
    try:
        data = json.loads(raw.decode("utf-8"))
    except (ValueError, RecursionError) as exc:  # UnicodeDecodeError, JSONDecodeError, a 5000-digit int
        raise PrimerError(f"{path}: its data entry is not JSON ({shown(str(exc), 200)})") from None
    if not isinstance(data, dict):
        raise PrimerError(f"{path}: its data entry is not a JSON object")
    return data


def _tensors(raw: bytes, path: Path, name: str) -> Any:
    _bounded_archive(raw, path, name)
    try:
        return torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:  # the weights-only unpickler refuses anything but tensors, in many ways
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        # torch's message goes on to advise turning the check off: what it refused is enough.
        first = first.split(" In PyTorch", 1)[0].split(" Re-running", 1)[0].rstrip(" .:")
        raise PrimerError(f"{path}: {name} holds more than tensors ({first[:200]})") from None


def _bounded_archive(raw: bytes, path: Path, name: str) -> None:
    """A `.pth` is a zip of its own: what its records declare they inflate to is bounded before
    torch reads any, as the entry itself was (a 1 MB record can hold a GB of zeros)."""
    if not zipfile.is_zipfile(io.BytesIO(raw)):
        return  # an older format: read as it is, bounded by the entry's own size
    with zipfile.ZipFile(io.BytesIO(raw)) as inner:
        members = inner.infolist()
        if len(members) > 10_000 or sum(m.file_size for m in members) > MAX_ENTRY:
            raise PrimerError(f"{path}: {name} inflates past {MAX_ENTRY // 2**20} MiB; refusing this zip")


def _int(value: Any) -> int:
    return value if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**62 else 0


def _schedule_value(entry: Any, path: Path, key: str) -> float:
    """SB3 pickles constant schedules; their readable form says `ConstantSchedule(val=X)`."""
    if isinstance(entry, int | float) and not isinstance(entry, bool):
        return float(entry)
    text = str(entry.get("value_schedule", "")) if isinstance(entry, dict) else ""
    prefix = "ConstantSchedule(val="
    if text.startswith(prefix) and text.endswith(")"):
        try:
            return float(text[len(prefix) : -1])
        except ValueError:
            pass
    raise PrimerError(f"{path}: {key} is not a constant Primer can read without unpickling")


_MARK = object()
_OTHER = object()
_STRING_OPS = {
    "STRING",
    "BINSTRING",
    "SHORT_BINSTRING",
    "UNICODE",
    "SHORT_BINUNICODE",
    "BINUNICODE",
    "BINUNICODE8",
}
_REFUSED_OPS = {"EXT1", "EXT2", "EXT4", "PERSID", "BINPERSID", "NEXT_BUFFER", "READONLY_BUFFER"}
"""Opcodes that reach objects no global names (the copyreg extension registry, persistent ids,
out-of-band buffers): SB3 never writes them, and what they would load cannot be checked."""


def globals_of(blob: bytes) -> set[str]:
    """`module.name` of every global a pickle would import, found by running its opcodes on a
    stack of stand-ins (never on objects): strings are tracked through the stack and the memo
    exactly as the unpickler moves them, so a name pushed, hidden in the memo or popped is the
    name it uses. A stream that does anything this cannot follow raises ValueError."""
    found: set[str] = set()
    stack: list[object] = []
    memo: dict[int, object] = {}

    def pop() -> object:
        if not stack or stack[-1] is _MARK:
            raise ValueError("the pickle pops more than it pushed")
        return stack.pop()

    for op, arg, _ in pickletools.genops(blob):
        name = op.name
        if name in _REFUSED_OPS:
            raise ValueError(f"the pickle uses {name}, which Primer does not follow")
        if name in _STRING_OPS:
            stack.append(str(arg.decode("latin-1") if isinstance(arg, bytes) else arg))
        elif name in ("GLOBAL", "INST"):
            found.add(str(arg).replace(" ", "."))
            if name == "INST":
                _pop_to_mark(stack)
            stack.append(_OTHER)
        elif name == "STACK_GLOBAL":
            attr, module = pop(), pop()
            if not (isinstance(module, str) and isinstance(attr, str)):
                raise ValueError("STACK_GLOBAL with a name that is not a plain string")
            found.add(f"{module}.{attr}")
            stack.append(_OTHER)
        elif name == "MEMOIZE":
            if not stack:
                raise ValueError("MEMOIZE on an empty stack")
            memo[len(memo)] = stack[-1]
        elif name in ("PUT", "BINPUT", "LONG_BINPUT"):
            if not stack:
                raise ValueError(f"{name} on an empty stack")
            memo[int(str(arg))] = stack[-1]
        elif name in ("GET", "BINGET", "LONG_BINGET"):
            key = int(str(arg))
            if key not in memo:
                raise ValueError(f"{name} of memo slot {key}, which holds nothing")
            stack.append(memo[key])
        elif name == "DUP":
            if not stack:
                raise ValueError("DUP on an empty stack")
            stack.append(stack[-1])
        else:
            before = [x.name for x in op.stack_before]
            if "mark" in before:
                _pop_to_mark(stack)
                before = before[: before.index("mark")]
            for _ in before:
                pop()
            stack.extend(_MARK if x.name == "mark" else _OTHER for x in op.stack_after)
    return found


def _pop_to_mark(stack: list[object]) -> None:
    while stack and stack[-1] is not _MARK:
        stack.pop()
    if not stack:
        raise ValueError("the pickle pops to a mark it never set")
    stack.pop()


def _scan(key: str, encoded: Any, path: Path) -> None:
    try:
        blob = base64.b64decode(str(encoded).encode(), validate=True)
        names = globals_of(blob)
    except (binascii.Error, ValueError) as exc:
        raise PrimerError(f"{path}: entry {key!r} is not a well-formed pickle ({exc})") from None
    bad = sorted(n for n in names if n not in _SAFE_GLOBALS)
    if bad:
        raise PrimerError(f"{path}: entry {key!r} would import {', '.join(bad)}; refusing this zip")


def _check_space(entry: Any, space: spaces.Space[Any], key: str, path: Path) -> None:
    """The zip's readable description of a space must describe the env's space."""
    ok = False
    if isinstance(entry, dict):
        kind = str(entry.get(":type:", ""))
        if isinstance(space, spaces.Discrete):
            ok = "spaces.discrete.Discrete" in kind and str(entry.get("n")) == str(int(space.n))
        elif isinstance(space, spaces.Box):
            ok = "spaces.box.Box" in kind and list(entry.get("_shape") or []) == list(space.shape)
    if not ok:
        raise PrimerError(f"{path}: its {key} space is not this env's {space}")
