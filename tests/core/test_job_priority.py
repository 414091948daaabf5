"""Jobs run behind people: lower niceness and, as a session leader, a lower scheduling group."""

import subprocess
import sys
from pathlib import Path

import pytest

from core.jobs.priority import AUTOGROUP, JOB_NICENESS

PROBE = (
    "import os; from pathlib import Path; from core.jobs.priority import run_behind_people; "
    "run_behind_people(); run_behind_people(); g = Path('/proc/self/autogroup'); "
    "print(os.nice(0), g.read_text().split('nice')[-1].strip() if g.exists() else '-')"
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
    if AUTOGROUP.exists():
        assert group == str(JOB_NICENESS)


@pytest.mark.skipif(not AUTOGROUP.exists(), reason="no scheduling groups by session here")
def test_a_job_inside_a_persons_session_leaves_that_session_alone() -> None:
    before = AUTOGROUP.read_text()
    nice, group = probe(new_session=False)
    assert nice == JOB_NICENESS and group == before.split("nice")[-1].strip()
    assert AUTOGROUP.read_text() == before
