"""The sweep cache: one JSON file per finished point, keyed by what made its numbers.

A point's key is the SHA-256 of its resolved scenario (every field, as the run sees
it, and the vehicle file's content digest) and of the package's code
(:func:`code_hash`: the bytes of every source and data file of ``savgs_rig``, not
the version, which an editable install does not bump). So an interrupted sweep
resumes where it stopped, a repeated one is served from the cache, and any change
of code or input recomputes. Entries are written atomically (a unique temporary
file renamed into place), so Ctrl-C leaves whole entries or none.
"""

from __future__ import annotations

import hashlib
import json
from functools import lru_cache
from pathlib import Path

from savgs_rig.results.outputs import jsonable, write_json_atomic

CACHE_SCHEMA = "savgs-rig.sweep-cache/1"
#: Files of the package that make a run's numbers (code and shipped data).
CODE_SUFFIXES = (".py", ".yaml")


@lru_cache(maxsize=4)
def code_hash(root: str | None = None) -> str:
    """SHA-256 (hex) of the package's source and data files (path and bytes of each).

    Parameters
    ----------
    root : str, optional
        The package folder; default the imported ``savgs_rig``'s.
    """
    base = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    files = sorted(p for p in base.rglob("*") if p.suffix in CODE_SUFFIXES and p.is_file()
                   and "__pycache__" not in p.parts)
    for p in files:
        rel = p.relative_to(base).as_posix().encode()
        data = p.read_bytes()
        h.update(len(rel).to_bytes(8, "little") + rel + len(data).to_bytes(8, "little") + data)
    return h.hexdigest()


def point_key(scenario, code: str) -> str:
    """The cache key of a resolved scenario under code hash ``code``."""
    vf = scenario.vehicle_file
    road = scenario.road
    # A file the scenario names enters by its content, not only its path: an edited
    # vehicle file or road profile recomputes its points.
    doc = {"scenario": scenario.model_dump(mode="json"),
           "vehicle_sha256": vf.sha256 if vf is not None else None,
           "road_sha256": road.profile.sha256 if road.type == "profile" else None,
           # The scaled a_w's lambda hangs on whether road.length_scale is *stated*,
           # which model_dump does not show (stated 1 and default 1 dump alike).
           "comfort_length_scale": scenario.comfort_length_scale,
           "code": code}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, allow_nan=False).encode()).hexdigest()


class Cache:
    """Finished points under ``folder/<key[:2]>/<key>.json``."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)

    def _path(self, key: str) -> Path:
        return self.folder / key[:2] / f"{key}.json"

    def get(self, key: str) -> dict | None:
        """The cached result of ``key`` or None (a missing or unreadable entry)."""
        try:
            doc = json.loads(self._path(key).read_text())
        except (OSError, ValueError):
            return None
        if not isinstance(doc, dict) or doc.get("schema") != CACHE_SCHEMA \
                or doc.get("key") != key:
            return None
        return doc.get("result")

    def put(self, key: str, result: dict) -> None:
        """Store ``result`` (a point's outcome, JSON data) under ``key``."""
        write_json_atomic(self._path(key), {"schema": CACHE_SCHEMA, "key": key,
                                            "result": jsonable(result)})
