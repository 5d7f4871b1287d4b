"""Finished task results on disk: a JSON file rewritten atomically as tasks complete."""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from reach.task_keys import canonical
from sysid.errors import InputError
from sysid.files import check_output_target, regular_input, write_atomic

__all__ = ["ResultStore"]


def _digest(result: Any) -> str:
    """SHA-256 of a stored result's canonical JSON."""
    return hashlib.sha256(json.dumps(result, sort_keys=True).encode()).hexdigest()


class ResultStore:
    """Finished task results in a JSON file, rewritten atomically as tasks complete.

    Entries are keyed by :func:`reach.task_keys.task_key`, so one file can hold tasks of
    several runs; a run with other settings or changed code simply finds no entry. Each entry
    carries the SHA-256 of its result: an entry edited or damaged since it was written is
    dropped (``dropped`` counts them) and its task runs again. Results are kept as JSON
    (tuples become lists, dictionary keys strings); :meth:`put` returns that form so a
    resumed run returns exactly what a fresh one does.

    Parameters
    ----------
    path : str or Path
        The file; created on the first write. An existing file must be one this class wrote.
    min_interval_s : float
        Rewrites are at most this often [s], except the last (:meth:`flush` with ``force``).

    Raises
    ------
    InputError
        If ``path`` exists and is not a regular file or not a results file.
    """

    FORMAT = "sfe-executor-results"

    def __init__(self, path: str | Path, min_interval_s: float = 1.0):
        self.path = check_output_target(path)
        self.min_interval_s = min_interval_s
        self._entries: dict[str, dict] = {}
        if self.path.exists():
            regular_input(self.path, "results file")
            try:
                data = json.loads(self.path.read_text())
            except (ValueError, UnicodeDecodeError):
                raise InputError(f"results file {self.path} is not JSON") from None
            if not isinstance(data, dict) or data.get("format") != self.FORMAT \
                    or not isinstance(data.get("entries"), dict):
                raise InputError(f"{self.path} is not a results file of sfe (format "
                                 f"{self.FORMAT!r})")
            # an entry whose result does not match its checksum (edited, cut) is dropped:
            # its task runs again
            self._entries = {k: e for k, e in data["entries"].items()
                             if isinstance(e, dict) and e.get("sha256") == _digest(e.get("result"))}
            self.dropped = len(data["entries"]) - len(self._entries)
        else:
            self.dropped = 0
        self._dirty, self._written = False, 0.0

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, key: str) -> bool:
        return key in self._entries

    def get(self, key: str) -> Any:
        """The stored result of task ``key`` (KeyError if absent)."""
        return self._entries[key]["result"]

    def put(self, key: str, task: Mapping[str, Any], result: Any) -> Any:
        """Store a result; returns its JSON form (what :meth:`get` gives on a rerun)."""
        stored = json.loads(json.dumps(result))
        self._entries[key] = {"task": canonical(task), "result": stored, "sha256": _digest(stored)}
        self._dirty = True
        return stored

    def flush(self, force: bool = False) -> None:
        """Write the file if it changed (throttled unless ``force``)."""
        now = time.monotonic()
        if self._dirty and (force or now - self._written >= self.min_interval_s):
            data = {"format": self.FORMAT, "entries": self._entries}
            write_atomic(self.path, (json.dumps(data) + "\n").encode())
            self._dirty, self._written = False, now
