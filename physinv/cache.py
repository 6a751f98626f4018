"""A small on-disk cache for results that are expensive to compute and cheap to store.

Entries are pickles named by the sha256 of their key (a JSON-able dict that must name everything
the result depends on, including ``physinv.__version__``), written atomically, in
``$PHYSINV_CACHE`` (``off`` disables it; the folder the OpenSim import cache uses too) or else
``$XDG_CACHE_HOME/physinv`` (default ``~/.cache/physinv``). An unreadable or stale entry is recomputed and replaced; a cache
folder that cannot be written is skipped silently (caching is only ever an optimization).
"""
from __future__ import annotations

import hashlib
import json
import os
import pickle
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping, TypeVar

T = TypeVar("T")


def cache_root(env: Mapping[str, str] | None = None) -> Path | None:
    """physinv's cache folder (identification results here, the OpenSim import cache in
    :mod:`physinv.io.opensim.cache`), or None when disabled (``PHYSINV_CACHE=off``)."""
    env = os.environ if env is None else env
    v = env.get("PHYSINV_CACHE")
    if v is not None and v.strip().lower() in ("off", "0", "none", "no", "false", ""):
        return None
    if v:
        return Path(v).expanduser()
    xdg = env.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "physinv"


def key_digest(namespace: str, key: dict[str, Any]) -> str:
    """sha256 of the namespace and the key (sorted JSON)."""
    text = json.dumps({"namespace": namespace, **key}, sort_keys=True, default=repr)
    return hashlib.sha256(text.encode()).hexdigest()


def cached(namespace: str, key: dict[str, Any], compute: Callable[[], T]) -> T:
    """``compute()``, or its stored result for this key."""
    folder = cache_root()
    if folder is None:
        return compute()
    path = folder / namespace / f"{key_digest(namespace, key)}.pkl"
    try:
        with open(path, "rb") as f:
            stored = pickle.load(f)
        if stored.get("key") == json.loads(json.dumps(key, sort_keys=True, default=repr)):
            return stored["value"]
    except Exception:  # missing, truncated or from an incompatible version: recompute
        pass
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".pkl")
        with os.fdopen(fd, "wb") as f:
            pickle.dump({"key": json.loads(json.dumps(key, sort_keys=True, default=repr)), "value": value}, f,
                        protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except OSError:
        pass
    return value
