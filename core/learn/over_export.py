"""Export a primitive for use outside Primer: an SB3 zip, or for a policy over primitives a
bundle that runs with numpy and Stable-Baselines3 alone (`core.learn.over_runner`, shipped in
it as `run_over.py`; the format is in its note and in docs/options.md)."""

import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from torch import nn

from core.common.errors import PrimerError
from core.common.fileio import check_output, write_with
from core.learn.discriminator import Discriminator
from core.learn.goal_options import option_of
from core.learn.nets import MLP
from core.learn.over_policy import level_of, load_top
from core.learn.over_runner import FORMAT, VERSION
from core.learn.policy_store import export_zip
from core.learn.primitives import PrimitiveInfo, env_spaces, export_primitive, get_primitive, load_model
from core.store.workspace import Workspace

RUNNER = Path(__file__).with_name("over_runner.py")


def export_any_primitive(ws: Workspace, name: str, out: Path | str, force: bool = False) -> PrimitiveInfo:
    """Primitive `name` written to `out` (a .zip): an SB3 zip, or a policy over primitives'
    bundle; refuses to overwrite a file unless `force`."""
    info = get_primitive(ws, name)
    if info.kind != "over":
        return export_primitive(ws, name, out, force)
    out = check_output(out, force, ws.root)
    if out.suffix != ".zip":
        raise PrimerError(f"--out must end in .zip (the bundle is a zip file): {out}")
    bundle = over_bundle(ws, info)

    def write(fh: Any) -> None:
        fh.write(bundle)

    write_with(out, write)
    return info


def over_bundle(ws: Workspace, info: PrimitiveInfo) -> bytes:
    """The bundle's bytes: manifest.json, top.zip, menu/<i>.zip, ends/<i>.npz, run_over.py; a
    menu item that is a policy over primitives is such a bundle itself."""
    level_of(ws, info.name)  # a stored menu too deep, or naming itself, is refused first
    config, top = load_top(ws, info)
    menu: list[dict[str, Any]] = []
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("top.zip", _sb3(top))
        for i, name in enumerate(config.menu):
            sub = get_primitive(ws, name)
            kind = "over" if sub.kind == "over" else "primitive"
            item: dict[str, Any] = {"name": name, "kind": kind, "policy": f"menu/{i}.zip", "end": None}
            z.writestr(item["policy"], over_bundle(ws, sub) if kind == "over" else _sb3(load_model(ws, sub)))
            option = option_of(ws, name)
            if option is not None:
                arrays, spec = goal_prob_arrays(option.disc, env_spaces(ws)[1])
                item["end"] = {
                    **option.end.to_json(),
                    "with_action": option.with_action,
                    "discriminator": f"ends/{i}.npz",
                    **spec,
                }
                z.writestr(item["end"]["discriminator"], _npz(arrays))
            menu.append(item)
        manifest = {
            "format": FORMAT,
            "version": VERSION,
            "primitive": info.name,
            "env_id": ws.env_id,
            "env_kwargs": ws.env_kwargs,
            "segment": config.segment,
            "top": "top.zip",
            "menu": menu,
        }
        z.writestr("manifest.json", json.dumps(manifest, indent=1))
        z.writestr("run_over.py", RUNNER.read_text(encoding="utf-8"))
    return buf.getvalue()


def goal_prob_arrays(
    disc: Discriminator, action_space: spaces.Space[Any]
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """A discriminator as plain arrays and the fields `over_runner.GoalProb` reads: each
    member's standardisation and linear layers, the mask of ignored components, the range."""
    arrays: dict[str, np.ndarray] = {}
    layers = 0
    for m, member in enumerate(disc.members):
        assert isinstance(member, MLP)
        arrays[f"m{m}.mean"] = member.norm.mean.numpy().astype(np.float32)
        arrays[f"m{m}.std"] = member.norm.std.numpy().astype(np.float32)
        linears = [layer for layer in member.body if isinstance(layer, nn.Linear)]
        layers = len(linears)
        for k, layer in enumerate(linears):
            arrays[f"m{m}.w{k}"] = layer.weight.detach().numpy().astype(np.float32)
            arrays[f"m{m}.b{k}"] = layer.bias.detach().numpy().astype(np.float32)
    dim = arrays["m0.mean"].shape[0]
    mask = np.ones(dim, dtype=np.float32)
    mask[list(disc.ignore)] = 0.0
    arrays["mask"] = mask
    support = disc.support
    arrays["lo"] = np.zeros(dim, np.float32) if support is None else np.asarray(support.lo, np.float32)
    arrays["hi"] = np.ones(dim, np.float32) if support is None else np.asarray(support.hi, np.float32)
    spec = {
        "members": len(disc.members),
        "layers": layers,
        "decay": 0.0 if support is None else float(support.decay),
        "n_actions": int(disc.n_actions or 0),
        "action": "one-hot" if isinstance(action_space, spaces.Discrete) else "raw",
    }
    return arrays, spec


def _sb3(model: Any) -> bytes:
    buf = io.BytesIO()
    export_zip(model, buf)
    return buf.getvalue()


def _npz(arrays: dict[str, np.ndarray]) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, allow_pickle=False, **arrays)
    return buf.getvalue()
