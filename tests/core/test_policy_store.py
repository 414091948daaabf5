"""Policies stored without pickle: round trips, resumable optimizer state, and crafted SB3 zips refused."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO

from core.cli import main
from core.common.errors import PrimerError
from core.envs.env import make_env
from core.learn.policy_store import CONFIG, load_ppo, read_sb3_zip, save_policy
from core.learn.primitives import get_primitive, load_policy
from core.store.workspace import Workspace
from tests.core.hostile import assert_refused, craft_zip, snapshot

OBS = np.random.default_rng(0).normal(size=(6, 8)).astype(np.float32)


def probs(model: PPO) -> torch.Tensor:
    with torch.no_grad():
        return model.policy.get_distribution(torch.as_tensor(OBS)).distribution.probs  # type: ignore[no-any-return]


@pytest.fixture
def model() -> PPO:
    env = make_env("LunarLander-v3")
    return PPO("MlpPolicy", env, seed=1, n_steps=64, batch_size=32, n_epochs=1, device="cpu")


def test_round_trip_acts_the_same_and_keeps_the_optimizer(model: PPO, tmp_path: Path) -> None:
    model.learn(64)
    save_policy(model, tmp_path / "p", optimizer=True)
    again = load_ppo(tmp_path / "p")
    assert torch.equal(probs(model), probs(again)) and again.num_timesteps == model.num_timesteps
    a = model.policy.optimizer.state_dict()["state"][0]["exp_avg"]
    assert torch.equal(again.policy.optimizer.state_dict()["state"][0]["exp_avg"], a)
    assert sorted(p.suffix for p in (tmp_path / "p").iterdir()) == [".json", ".safetensors"]


def test_a_clean_sb3_zip_is_read_without_unpickling(model: PPO, tmp_path: Path) -> None:
    model.save(tmp_path / "m.zip")
    env = make_env("LunarLander-v3")
    loaded = read_sb3_zip(tmp_path / "m.zip", (env.observation_space, env.action_space))
    assert torch.equal(probs(model), probs(loaded))


@pytest.mark.parametrize("entry", ["observation_space", "lr_schedule", "policy_class"])
def test_a_crafted_zip_is_refused_and_runs_nothing(model: PPO, tmp_path: Path, entry: str) -> None:
    model.save(tmp_path / "m.zip")
    marker = tmp_path / "pwned"
    crafted = craft_zip(tmp_path / "m.zip", tmp_path / "evil.zip", marker, entry)
    env = make_env("LunarLander-v3")
    with pytest.raises(PrimerError, match="would import"):
        read_sb3_zip(crafted, (env.observation_space, env.action_space))
    assert not marker.exists()


def test_a_zip_for_another_env_is_refused(model: PPO, tmp_path: Path) -> None:
    model.save(tmp_path / "m.zip")
    env = make_env("CartPole-v1")
    with pytest.raises(PrimerError, match="space"):
        read_sb3_zip(tmp_path / "m.zip", (env.observation_space, env.action_space))


def test_damaged_weights_are_refused(model: PPO, tmp_path: Path) -> None:
    save_policy(model, tmp_path / "p")
    weights = next((tmp_path / "p").glob("*.safetensors"))
    raw = bytearray(weights.read_bytes())
    raw[-10] ^= 0xFF
    weights.write_bytes(bytes(raw))
    with pytest.raises(PrimerError, match="checksum"):
        load_ppo(tmp_path / "p")
    (tmp_path / "p" / CONFIG).write_text("{not json")
    with pytest.raises(PrimerError, match="cannot read"):
        load_ppo(tmp_path / "p")


def _as_legacy(ws: Workspace, name: str, zip_path: Path) -> Path:
    """Make primitive `name` look as an older Primer stored it: only an SB3 zip."""
    d = ws.path(get_primitive(ws, name).path)
    for f in d.iterdir():
        if f.name != "config.json":
            f.unlink()
    shutil.copyfile(zip_path, d / "model.zip")
    return d


def test_primitives_from_older_workspaces_still_load(demo_ws: Workspace, tmp_path: Path) -> None:
    before = load_policy(demo_ws, "p1").model
    before.save(tmp_path / "p1.zip")
    _as_legacy(demo_ws, "p1", tmp_path / "p1.zip")
    assert torch.equal(probs(load_policy(demo_ws, "p1").model), probs(before))


def test_cli_refuses_a_crafted_primitive_zip(
    demo_ws: Workspace, demo_ws_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    load_policy(demo_ws, "p2").model.save(tmp_path / "p2.zip")
    marker = tmp_path / "pwned"
    _as_legacy(demo_ws, "p2", craft_zip(tmp_path / "p2.zip", tmp_path / "evil.zip", marker))
    before = snapshot(demo_ws_path)
    for args in (
        ["eval", "p2", "--episodes", "1"],
        ["record", "--episodes", "1", "--policy", "p2"],
        ["export", "p2", "--out", str(tmp_path / "out.zip")],
    ):
        code = main([*args, "-w", str(demo_ws_path)])
        assert_refused((code, *capsys.readouterr()), "would import")
    assert not marker.exists() and not (tmp_path / "out.zip").exists()
    assert snapshot(demo_ws_path) == before


def test_a_crafted_checkpoint_is_refused_on_resume(model: PPO, tmp_path: Path) -> None:
    """A job resumes from `checkpoint/`; one an older version left as an SB3 zip is read
    against the training env, and a crafted one is refused before anything runs."""
    model.save(tmp_path / "m.zip")
    marker = tmp_path / "pwned"
    (tmp_path / "checkpoint").mkdir()
    craft_zip(tmp_path / "m.zip", tmp_path / "checkpoint" / "model.zip", marker, "lr_schedule")
    with pytest.raises(PrimerError, match="would import"):
        load_ppo(tmp_path / "checkpoint", env=make_env("LunarLander-v3"))
    shutil.copyfile(tmp_path / "m.zip", tmp_path / "round-1.zip")
    resumed = load_ppo(tmp_path / "round-1", env=make_env("LunarLander-v3"))
    assert torch.equal(probs(resumed), probs(model)) and not marker.exists()


def test_a_damaged_zip_is_refused(model: PPO, tmp_path: Path) -> None:
    model.save(tmp_path / "m.zip")
    raw = (tmp_path / "m.zip").read_bytes()
    env = make_env("LunarLander-v3")
    for i, damaged in enumerate((raw[: len(raw) // 2], b"", raw[:100] + bytes(200) + raw[300:])):
        (tmp_path / f"d{i}.zip").write_bytes(damaged)
        with pytest.raises(PrimerError):
            read_sb3_zip(tmp_path / f"d{i}.zip", (env.observation_space, env.action_space))


def _recrafted(directory: Path, config: dict, tensors: dict[str, torch.Tensor]) -> None:
    """Rewrite a stored policy as someone who knows the format would: checksum and all."""
    from safetensors.torch import save as save_tensors

    from core.common.fileio import sha256_bytes

    data = save_tensors(tensors)
    (directory / config["weights"]).write_bytes(data)
    (directory / CONFIG).write_text(json.dumps(config | {"sha256": sha256_bytes(data)}))


def test_crafted_policies_with_valid_checksums_are_refused(model: PPO, tmp_path: Path) -> None:
    from safetensors.torch import load as load_tensors

    save_policy(model, tmp_path / "p", optimizer=True)
    config = json.loads((tmp_path / "p" / CONFIG).read_text())
    tensors = load_tensors((tmp_path / "p" / config["weights"]).read_bytes())
    cases: list[tuple[dict, dict[str, torch.Tensor], str]] = [
        ({"action_space": {"type": "Discrete", "n": 2**62}}, {}, "Primer handles 1 to 4096"),
        ({}, {"optimizer/x": torch.zeros(1)}, "unexpected optimizer entry"),
        ({}, {"optimizer/0/evil": torch.zeros(1)}, "unexpected optimizer entry"),
        ({"optimizer": [1]}, {}, "do not fit"),
        ({"optimizer": [{"params": [10**6]}]}, {}, "do not fit"),
        # 40 layers of 4096: gigabytes to build, refused before anything is.
        ({"policy_kwargs": {"net_arch": [4096] * 40}}, {}, "needs at least"),
    ]
    for change, extra, words in cases:
        _recrafted(tmp_path / "p", config | change, tensors | extra)
        with pytest.raises(PrimerError, match=words):
            load_ppo(tmp_path / "p")
    # A 5,000- or 100,000-digit number: refused in Primer's words, not Python's advice.
    for digits in (5_000, 100_000):
        (tmp_path / "p" / CONFIG).write_text(
            json.dumps(config).replace('"num_timesteps": ', '"num_timesteps": ' + "9" * digits + ', "x": ', 1)
        )
        with pytest.raises(PrimerError, match=f"cannot read .*an integer of {digits} digits") as caught:
            load_ppo(tmp_path / "p")
        assert "set_int_max_str_digits" not in str(caught.value)


def _ops(*parts: bytes | str) -> bytes:
    """A protocol-4 pickle from opcodes (bytes) and short strings (str)."""
    out = b"\x80\x04"
    for p in parts:
        out += p if isinstance(p, bytes) else b"\x8c" + bytes([len(p)]) + p.encode()
    return out + b"."


MEMOIZE, POP, STACK_GLOBAL, EMPTY_TUPLE, BINGET1 = b"\x94", b"0", b"\x93", b")", b"h\x01"
TRICKS = {
    # Names pushed and popped again: the last two strings seen are not the two on the stack.
    "stack": _ops("os", "system", "numpy", "ndarray", POP, POP, STACK_GLOBAL),
    # A tuple memoized first shifts every memo slot by one: slot 1 holds "os", not "numpy".
    "memo": _ops(
        EMPTY_TUPLE, MEMOIZE, "os", MEMOIZE, "numpy", MEMOIZE, POP, POP, POP, BINGET1, "system", STACK_GLOBAL
    ),
    "extension": _ops(b"\x82\x01"),  # EXT1: an object from the copyreg registry
    # Names inside modules whose classes a zip may name, that run code themselves.
    "exec": _ops("numpy.testing._private.utils", "runstring", STACK_GLOBAL),
    "hub": _ops("torch.hub", "load", STACK_GLOBAL),
}


def test_pickle_tricks_are_followed_or_refused() -> None:
    from core.learn.sb3zip import globals_of

    assert globals_of(TRICKS["stack"]) == {"os.system"}
    assert globals_of(TRICKS["memo"]) == {"os.system"}
    with pytest.raises(ValueError, match="EXT1"):
        globals_of(TRICKS["extension"])
    with pytest.raises(ValueError, match="pops more"):
        globals_of(_ops(POP, POP))


def test_only_the_exact_names_sb3_writes_pass(tmp_path: Path) -> None:
    """Every space kind's zip Primer reads, seeded or not, passes the names' check (and the
    names beside them in the same modules do not: `TRICKS`)."""
    import gymnasium as gym
    from gymnasium import spaces

    from core.learn.sb3zip import read_zip

    class Env(gym.Env):  # type: ignore[type-arg]
        def __init__(self, o: spaces.Space, a: spaces.Space) -> None:  # type: ignore[type-arg]
            self.observation_space, self.action_space = o, a

    for obs, act in (
        (spaces.Box(-1, 1, (3,), np.float32), spaces.Discrete(4)),
        (spaces.Box(-1, 1, (3,), np.float32), spaces.Box(-1, 1, (2,), np.float32)),
    ):
        for seeded in (False, True):
            if seeded:
                obs.seed(1)
                act.seed(2)
            PPO("MlpPolicy", Env(obs, act), n_steps=64, batch_size=64, device="cpu").save(tmp_path / "m.zip")
            assert read_zip(tmp_path / "m.zip", (obs, act)).hyper["n_steps"] == 64


def test_a_weights_record_that_inflates_past_the_bound_is_refused_before_it_is_read(
    model: PPO, tmp_path: Path
) -> None:
    import io
    import tracemalloc
    import zipfile

    from core.learn.sb3zip import read_zip

    model.save(tmp_path / "m.zip")
    with zipfile.ZipFile(tmp_path / "m.zip") as src:
        parts = {n: src.read(n) for n in src.namelist()}
    bomb = io.BytesIO()
    torch.save({"w": torch.zeros(2**25)}, bomb)  # 128 MiB of zeros
    with (
        zipfile.ZipFile(io.BytesIO(bomb.getvalue())) as plain,
        zipfile.ZipFile(squeezed := io.BytesIO(), "w", zipfile.ZIP_DEFLATED) as out,
    ):
        for info in plain.infolist():
            out.writestr(info.filename, plain.read(info.filename))
    lies = io.BytesIO()
    torch.save({"x": torch.zeros(1)}, lies)
    env = make_env("LunarLander-v3")
    for name, blob, said in (
        ("policy.pth", squeezed.getvalue(), "inflates past 64 MiB"),
        ("pytorch_variables.pth", b"not a tensor file", "pytorch_variables.pth holds more than tensors"),
    ):
        with zipfile.ZipFile(tmp_path / "evil.zip", "w", zipfile.ZIP_DEFLATED) as dst:
            for n, b in {**parts, name: blob}.items():
                dst.writestr(n, b)
        tracemalloc.start()
        with pytest.raises(PrimerError, match=said) as err:
            read_zip(tmp_path / "evil.zip", (env.observation_space, env.action_space))
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < 80 * 2**20 and "weights_only" not in str(err.value) and "PyTorch" not in str(err.value)


def test_tricked_zips_are_refused_and_never_converted(
    demo_ws: Workspace, demo_ws_path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    load_policy(demo_ws, "p2").model.save(tmp_path / "p2.zip")
    for name, blob in TRICKS.items():
        evil = craft_zip(tmp_path / "p2.zip", tmp_path / f"{name}.zip", tmp_path / "x", blob=blob)
        d = _as_legacy(demo_ws, "p2", evil)
        code = main(["eval", "p2", "--episodes", "1", "-w", str(demo_ws_path)])
        assert_refused((code, *capsys.readouterr()), "p2")
        before = snapshot(demo_ws_path)
        main(["doctor", "--repair", "-w", str(demo_ws_path)])
        assert "not converted" in capsys.readouterr().out
        assert (d / "model.zip").read_bytes() == evil.read_bytes() and snapshot(demo_ws_path) == before


@pytest.mark.parametrize("kwargs", [{}, {"policy_kwargs": {"activation_fn": torch.nn.ReLU}}])
def test_a_primitive_gives_sb3s_probabilities_to_the_bit(kwargs: dict[str, object]) -> None:
    from core.learn.primitives import PrimitivePolicy

    trained = PPO("MlpPolicy", make_env("LunarLander-v3"), seed=2, n_steps=64, batch_size=32, **kwargs)
    trained.learn(64)  # weights away from their initial values
    policy = PrimitivePolicy(trained, "p")
    assert (policy._layers is None) == bool(kwargs)  # the plain path only for SB3's default net
    obs = np.random.default_rng(3).normal(size=(300, 8)).astype(np.float32)
    for batch in (obs, *obs[:20, None]):
        assert np.array_equal(policy.probs(batch), probs_of(trained, batch))


def probs_of(model: PPO, obs: np.ndarray) -> np.ndarray:
    with torch.no_grad():
        dist = model.policy.get_distribution(torch.as_tensor(obs)).distribution
    return np.asarray(dist.probs.numpy(), dtype=np.float64)
