"""The response cache: one SQLite file, safe for several writing processes.

Like inspect_ai's model cache, the key hashes only what changes the answer: the model,
the messages or prompt, the sampling parameters and a sample index; never a URL, a
timeout or an API key. The first answer stored for a key is the answer: a writer that
finds the key taken adopts the stored one, so a live run and its replay from the cache
see the same texts, byte for byte. Only complete answers are stored by default (text
not empty, not cut by ``max_tokens``; :func:`cpartnr.llm.answers.complete_answer`).
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from cpartnr.paths import cache_home

_SCHEMA = """
CREATE TABLE IF NOT EXISTS responses (
    key TEXT PRIMARY KEY,
    model TEXT NOT NULL,
    text TEXT NOT NULL,
    prompt_tokens INTEGER NOT NULL,
    completion_tokens INTEGER NOT NULL,
    latency_s REAL NOT NULL,
    finish_reason TEXT NOT NULL
)
"""


def default_cache_path() -> Path:
    """``llm-cache.sqlite`` in :func:`cpartnr.paths.cache_home`."""
    return cache_home() / "llm-cache.sqlite"


def cache_key(
    model: str,
    *,
    messages: list[dict[str, str]] | None,
    prompt: str | None,
    sampling: Mapping[str, object],
    sample_index: int,
    policy: str | None = None,
) -> str:
    """The SHA-256 of the canonical JSON of what decides an answer.

    ``policy`` names what the cache keeps when it is not the default (complete answers
    only): a client that keeps answers cut by ``max_tokens`` (``keep-cut-answers``) has keys of its
    own. The default adds nothing, so the keys of earlier caches stay valid.
    """
    payload: dict[str, object] = {
        "model": model,
        "messages": messages,
        "prompt": prompt,
        "sampling": dict(sampling),
        "sample_index": sample_index,
    }
    if policy is not None:
        payload["policy"] = policy
    canonical = json.dumps(payload, sort_keys=True, ensure_ascii=False, separators=(",", ":"))
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class CachedResponse:
    """A stored answer (its latency is the one measured when it was generated)."""

    text: str
    prompt_tokens: int
    completion_tokens: int
    latency_s: float
    finish_reason: str


@dataclass(frozen=True)
class CacheStats:
    """What a cache file holds."""

    path: Path
    entries: int
    bytes: int
    by_model: dict[str, int]


class ResponseCache:
    """A key-value store of completions in one SQLite file (WAL, busy timeout).

    Args:
        path: the file; its folder is made if missing.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # isolation_level=None: every statement commits at once, so a kill -9 loses
        # at most the answer being written, and other processes see entries at once.
        self._db = sqlite3.connect(
            self.path, timeout=60.0, isolation_level=None, check_same_thread=False
        )
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.execute(_SCHEMA)

    def get(self, key: str) -> CachedResponse | None:
        """The stored answer for a key, or None."""
        row = self._db.execute(
            "SELECT text, prompt_tokens, completion_tokens, latency_s, finish_reason"
            " FROM responses WHERE key = ?",
            (key,),
        ).fetchone()
        if row is None:
            return None
        return CachedResponse(str(row[0]), int(row[1]), int(row[2]), float(row[3]), str(row[4]))

    def put(self, key: str, model: str, response: CachedResponse) -> CachedResponse:
        """Store an answer unless the key is taken; return the answer the cache holds."""
        self._db.execute(
            "INSERT OR IGNORE INTO responses VALUES (?, ?, ?, ?, ?, ?, ?)",
            (
                key,
                model,
                response.text,
                response.prompt_tokens,
                response.completion_tokens,
                response.latency_s,
                response.finish_reason,
            ),
        )
        stored = self.get(key)
        return response if stored is None else stored

    def discard(self, key: str) -> None:
        """Forget one answer (a stored answer that is not complete, see the client)."""
        self._db.execute("DELETE FROM responses WHERE key = ?", (key,))

    def stats(self) -> CacheStats:
        """Entries in total and per model, and the file size."""
        rows = self._db.execute(
            "SELECT model, COUNT(*) FROM responses GROUP BY model ORDER BY model"
        ).fetchall()
        by_model = {str(model): int(count) for model, count in rows}
        size = sum(
            p.stat().st_size
            for p in (self.path, Path(f"{self.path}-wal"), Path(f"{self.path}-shm"))
            if p.exists()
        )
        return CacheStats(self.path, sum(by_model.values()), size, by_model)

    def clear(self, model: str | None = None) -> int:
        """Delete every entry (or one model's); return how many went."""
        if model is None:
            cursor = self._db.execute("DELETE FROM responses")
        else:
            cursor = self._db.execute("DELETE FROM responses WHERE model = ?", (model,))
        self._db.execute("VACUUM")
        return int(cursor.rowcount)

    def close(self) -> None:
        """Close the file."""
        self._db.close()
