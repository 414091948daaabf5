"""What Primer starts with when nothing else is said (`data/defaults.json`): the env of the
default workspace and the default case study. Shipped data, not code, so no generic module
has to name a particular env."""

import json
from functools import cache

from core.common.errors import PrimerError
from core.common.paths import DATA_DIR

PATH = DATA_DIR / "defaults.json"


@cache
def _read() -> dict[str, str]:
    try:
        raw = json.loads(PATH.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise PrimerError(f"{PATH} cannot be read ({exc})") from None
    if not isinstance(raw, dict) or not all(isinstance(raw.get(k), str) for k in ("env_id", "study")):
        raise PrimerError(f"{PATH} must be a JSON object with text for env_id and study")
    return {"env_id": raw["env_id"], "study": raw["study"]}


def default_env() -> str:
    return _read()["env_id"]


def default_study() -> str:
    return _read()["study"]
