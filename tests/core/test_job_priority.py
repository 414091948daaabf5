"""Jobs run behind people: lower niceness and, as a session leader, a lower scheduling group."""

import subprocess
import sys
from pathlib import Path

import pytest

from core.jobs.priority import AUTOGROUP, JOB_NICENESS, session_group_niceness

PROBE = (
    "import os; from core.jobs.priority import run_behind_people, session_group_niceness; "
    "run_behind_people(); run_behind_people(); print(os.nice(0), session_group_niceness())"
)


def probe(new_session: bool) -> tuple[int, str]:
    out = subprocess.run(
        [sys.executable, "-c", PROBE],
        cwd=Path(__file__).resolve().parents[2],
        capture_output=True,
        text=True,
        check=True,
        start_new_session=new_session,
    ).stdout.split()
    return int(out[0]), out[1]


def test_a_job_leading_its_session_runs_behind_people() -> None:
    nice, group = probe(new_session=True)
    assert nice == JOB_NICENESS  # lowered once, not again by a second call
    if session_group_niceness() is not None:
        assert group == str(JOB_NICENESS)


@pytest.mark.skipif(session_group_niceness() is None, reason="no scheduling group by session here")
def test_a_job_inside_a_persons_session_leaves_that_session_alone() -> None:
    before = AUTOGROUP.read_text()
    nice, group = probe(new_session=False)
    assert nice == JOB_NICENESS and group == str(session_group_niceness())
    assert AUTOGROUP.read_text() == before


@pytest.mark.parametrize(
    ("text", "niceness"),
    [
        ("/autogroup-41 nice 0\n", 0),
        ("/autogroup-7 nice -3\n", -3),
        ("", None),
        ("nice\n", None),
        ("/autogroup-2 nice x\n", None),
    ],
)
def test_the_group_is_read_only_from_what_the_kernel_writes_for_one(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, text: str, niceness: int | None
) -> None:
    fake = tmp_path / "autogroup"
    fake.write_text(text)
    monkeypatch.setattr("core.jobs.priority.AUTOGROUP", fake)
    assert session_group_niceness() == niceness
