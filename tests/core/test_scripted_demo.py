"""The scripted demonstrator and the demo/demos/comparisons commands."""

import json

import numpy as np
import pytest

from core.envs.env import make_env
from core.envs.kits.lunarlander import LunarThumbnailer
from core.feedback.previews import PreviewRunner, parse_menu
from core.feedback.scripted_demonstrator import ScriptedDemonstrator, load_plan
from core.store.workspace import Workspace


def test_scripted_demonstrations_via_cli(demo_ws: Workspace) -> None:
    from core.cli import main

    def cli(*args: str) -> tuple[int, str]:
        import io
        from contextlib import redirect_stdout

        buf = io.StringIO()
        with redirect_stdout(buf):
            code = main([*args, "-w", str(demo_ws.root)])
        return code, buf.getvalue()

    code, out = cli(
        "demo",
        "--scripted",
        "lunarlander:land",
        "--primitives",
        "p1,repeat:0,repeat:2",
        "--episodes",
        "2",
        "--segment",
        "40",
        "--depth",
        "1",
        "--seed",
        "300",
        "--json",
    )
    assert code == 0
    report = json.loads(out)
    for key in ("episodes", "succeeded", "choices", "comparisons"):
        assert key in report
    assert report["episodes"] == 2 and report["comparisons"] == 2 * report["choices"] > 0
    code, out = cli("demos", "--json")
    demos = json.loads(out)
    assert [d["state"] for d in demos] == ["ended", "ended"] and demos[0][
        "who"
    ] == "scripted:lunarlander:land"
    assert sum(d["choices"] for d in demos) == report["choices"]
    code, out = cli("comparisons", "--json")
    assert code == 0 and len(json.loads(out)) == report["comparisons"]
    code, out = cli("demos", "--verify", str(demos[0]["id"]))
    assert code == 0 and "replays exactly" in out
    effort = json.loads(cli("effort", "--json")[1])
    assert effort["human_labels"] == 0 and effort["choices"] == {}  # a script's choices are not human effort


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["demo", "--scripted", "lunarlander:fly", "--primitives", "p1"], "no plan 'lunarlander:fly'"),
        (["demo", "--scripted", "lunarlander:land", "--primitives", "p1,zz"], "no primitive 'zz'"),
        (["demo", "--scripted", "lunarlander:land", "--primitives", "p1,p2,p3,p4,p1"], "twice"),
        (["demo", "--scripted", "lunarlander:land", "--primitives", "p1", "--segment", "0"], "--segment"),
        (["demos", "--verify", "42"], "no demonstration 42"),
        (["comparisons", "import", "/nonexistent.jsonl"], "no such file"),
    ],
)
def test_bad_demo_input_exits_2(
    demo_ws: Workspace, args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from core.cli import main

    assert main([*args, "-w", str(demo_ws.root)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_look_ahead_prefers_what_the_controller_can_land_from(demo_ws: Workspace) -> None:
    """From a reset, 60 steps of full throttle carry the lander off the top; engines off falls
    towards the pad, from where the heuristic lands. Depth 1 must see that."""
    menu = parse_menu(demo_ws, "repeat:2,repeat:0")
    runner = PreviewRunner(demo_ws, menu)
    try:
        chooser = ScriptedDemonstrator(runner, load_plan("lunarlander:land"), depth=1)
        previews = runner.run(5, np.zeros(0, dtype=np.int64), 60, [0, 0])
        values = [chooser.value(s, 1) for s in previews]
        assert chooser.choose(previews) == 1 and values[1] > values[0] + 100
    finally:
        runner.close()


def test_lunar_thumbnails_draw_the_lander_and_its_flame() -> None:
    env = make_env("LunarLander-v3")
    env.reset(seed=3)
    for _ in range(10):
        env.step(0)
    th = LunarThumbnailer(240)
    off, main = th.draw(env, 0), th.draw(env, 2)
    assert off.shape == (160, 240, 3)
    lander = np.all(off == (128, 102, 230), axis=2)
    assert lander.sum() > 20  # the body is there, in the upper half of the picture
    assert np.argwhere(lander)[:, 0].mean() < 80
    flame = np.all(main == (255, 140, 40), axis=2)
    assert flame.sum() > 3 and not np.all(off == (255, 140, 40), axis=2).any()
