"""What Primer starts with when nothing else is said (`data/defaults.json`): the env of the
default workspace and the default case study. Shipped data, not code, so no generic module
has to name a particular env."""

from functools import cache

from core.common.errors import PrimerError
from core.common.fileio import MAX_JSON_FILE, read_bounded
from core.common.jsonl import loads
from core.common.paths import DATA_DIR

PATH = DATA_DIR / "defaults.json"


@cache
def _read() -> dict[str, str]:
    try:  # bounded, and only a regular file: a FIFO or device there would never end
        raw = loads(read_bounded(PATH, MAX_JSON_FILE), str(PATH))
    except OSError as exc:
        raise PrimerError(f"{PATH} cannot be read ({exc})") from None
    if not isinstance(raw, dict) or not all(isinstance(raw.get(k), str) for k in ("env_id", "study")):
        raise PrimerError(f"{PATH} must be a JSON object with text for env_id and study")
    return {"env_id": raw["env_id"], "study": raw["study"]}


def default_env() -> str:
    return _read()["env_id"]


def default_study() -> str:
    return _read()["study"]
