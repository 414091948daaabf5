"""A comparison's seeds side by side, each in a process of its own.

Each seed's process runs its methods one after another, as a comparison on one seed would, so
it draws the same random numbers (a process's random states are its own; threads would share
them) and stores the same rows. It reports progress as JSON lines on its stdout and writes the
rest of its output to `seed-K/seed.log`. Run by `run_seeds_apart`:
`python -m core.study.compare.apart ROOT SEED [--backend B] [--slots N]`.
"""

import argparse
import contextlib
import json
import queue
import subprocess
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import IO, Any

from core.common.errors import PrimerError
from core.common.fileio import MAX_JSON_FILE, read_bounded
from core.common.jsonl import stored_loads
from core.jobs.settings import JobSettings

from .methods import Progress
from .one_seed import run_order, run_seed
from .spec import CompareConfig, row_path, seed_dir

SCALE = 100
"""Progress units per row: a seed's share moves with the phase it is in."""


class _Seed:
    """One seed's process, as the parent sees it."""

    def __init__(self, root: Path, seed: int, settings: JobSettings, events: "queue.Queue[Any]") -> None:
        self.seed = seed
        self.log_path = seed_dir(root, seed) / "seed.log"
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self.log = self.log_path.open("a", encoding="utf-8")
        cmd = [sys.executable, "-m", "core.study.compare.apart", str(root), str(seed)]
        cmd += ["--backend", settings.backend, "--slots", str(settings.slots)]
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=self.log, stdin=subprocess.DEVNULL, text=True
        )
        self.error = ""
        self.fraction = 0.0
        assert self.proc.stdout is not None
        self.reader = threading.Thread(target=_read, args=(seed, self.proc.stdout, events), daemon=True)
        self.reader.start()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.close()

    def close(self) -> None:
        self.reader.join(5)
        self.log.close()


def _read(seed: int, stream: IO[str], events: "queue.Queue[Any]") -> None:
    """Forward a seed process's lines until it closes its stdout (then the thread ends)."""
    for line in stream:
        events.put((seed, line))
    events.put((seed, None))


def run_seeds_apart(
    root: Path, cfg: CompareConfig, at_once: int, settings: JobSettings, progress: Progress
) -> None:
    """Every seed's methods, `at_once` seeds side by side; raises if any seed failed (the
    rows of the others are stored, so running again resumes)."""
    methods = run_order(cfg.methods)

    def stored(seed: int) -> int:
        return sum(row_path(root, m, seed).exists() for m in methods)

    rows_done = {s: stored(s) for s in cfg.seeds}
    waiting = [s for s in cfg.seeds if rows_done[s] < len(methods)]
    label = f"{len(cfg.seeds)} seeds, {min(at_once, len(waiting)) or 1} at once"
    total = len(cfg.seeds) * len(methods) * SCALE
    events: queue.Queue[Any] = queue.Queue()
    running: dict[int, _Seed] = {}
    failed: dict[int, str] = {}

    def report() -> None:
        done = sum(rows_done.values()) * SCALE
        done += sum(int(SCALE * r.fraction) for r in running.values())
        progress(label, min(done, total), total)

    try:
        report()
        while waiting or running:
            while waiting and len(running) < at_once:
                seed = waiting.pop(0)
                running[seed] = _Seed(root, seed, settings, events)
            try:
                seed, line = events.get(timeout=0.5)
            except queue.Empty:
                continue
            r = running[seed]
            if line is None:  # its process ended
                code = r.proc.wait()
                r.close()
                del running[seed]
                rows_done[seed] = stored(seed)
                if code != 0 or rows_done[seed] < len(methods):
                    failed[seed] = r.error or f"its process ended with code {code}; see {r.log_path}"
                report()
                continue
            if stored(seed) != rows_done[seed]:  # a row finished: its share starts again
                rows_done[seed], r.fraction = stored(seed), 0.0
            _take(r, line)
            report()
    finally:
        for r in running.values():
            r.stop()
    if failed:
        why = "; ".join(f"seed {s}: {msg}" for s, msg in sorted(failed.items()))
        raise PrimerError(f"{why} (the finished rows are kept: run the comparison again to resume)")


def _take(r: _Seed, line: str) -> None:
    """One line from a seed's process: its progress or its error."""
    try:
        event = json.loads(line)
    except json.JSONDecodeError:
        event = None
    if not isinstance(event, dict):
        r.log.write(line)  # something a library printed
        return
    if "error" in event:
        r.error = str(event["error"])
    elif "done" in event:
        total = max(int(event.get("total", 1)), 1)
        # A method's phases each run to full: the bar keeps the furthest, so it never goes back.
        r.fraction = max(r.fraction, min(max(int(event["done"]), 0) / total, 1.0))
        r.log.write(f"{time.strftime('%H:%M:%S')} {event.get('phase', '')} {event['done']}/{total}\n")
        r.log.flush()


def _emit(event: dict[str, Any]) -> None:
    sys.stdout.write(json.dumps(event) + "\n")
    sys.stdout.flush()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m core.study.compare.apart", description=__doc__)
    p.add_argument("root", type=Path)
    p.add_argument("seed", type=int)
    p.add_argument("--backend", default=None)
    p.add_argument("--slots", type=int, default=None)
    args = p.parse_args(argv)
    from core.jobs.settings import overridden

    last: dict[str, Any] = {"at": 0.0, "phase": ""}

    def progress(phase: str, done: int, total: int) -> None:
        now = time.monotonic()
        if phase != last["phase"] or done >= total or now - last["at"] > 1.0:  # a line a second
            last.update(at=now, phase=phase)
            _emit({"phase": phase, "done": done, "total": total})

    try:
        cfg = CompareConfig.from_json(stored_loads(read_bounded(args.root / "config.json", MAX_JSON_FILE)))
        if args.seed not in cfg.seeds:
            raise PrimerError(f"seed {args.seed} is not one of the comparison's seeds")
        with overridden(backend=args.backend, slots=args.slots):
            run_seed(args.root, cfg, args.seed, progress)
    except PrimerError as exc:
        _emit({"error": str(exc)})
        return 2
    except Exception as exc:
        traceback.print_exc()
        log = seed_dir(args.root, args.seed) / "seed.log"
        _emit({"error": f"{type(exc).__name__}: {exc} (the traceback is in {log})"})
        return 1
    return 0


if __name__ == "__main__":
    with contextlib.suppress(KeyboardInterrupt):
        sys.exit(main())
    sys.exit(130)
