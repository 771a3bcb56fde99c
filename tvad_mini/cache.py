"""Where tvad_mini keeps what it computes once per machine: $TVAD_CACHE, else ~/.cache/tvad_mini."""
from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    """$TVAD_CACHE if set, else ~/.cache/tvad_mini (not created here)."""
    return Path(os.environ.get("TVAD_CACHE") or Path.home() / ".cache" / "tvad_mini")


def write_json_atomically(path: Path, value) -> None:
    """Write `value` as JSON to `path` through a temporary file renamed into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as tmp:
        json.dump(value, tmp)
    os.replace(tmp.name, path)
