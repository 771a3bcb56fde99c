"""Where tvad_mini keeps files, and how it writes them: atomically, or not at all.

The cache folder is $TVAD_CACHE if set, else ~/.cache/tvad_mini.
"""
from __future__ import annotations

import contextlib
import glob
import os
import tempfile
import time
from pathlib import Path


REPOSITORY = Path(__file__).resolve().parent.parent   # where notebooks/, solutions/ and exercises/ live


def cache_dir() -> Path:
    """$TVAD_CACHE if set, else ~/.cache/tvad_mini (not created here)."""
    return Path(os.environ.get("TVAD_CACHE") or Path.home() / ".cache" / "tvad_mini")


STALE_SECONDS = 600     # a temporary file this old was left by a killed writer: no save takes that long


def remove_stale_temporaries(path: Path) -> None:
    """Remove the temporary files of earlier writes to `path` that a kill left behind."""
    for old in path.parent.glob(f".{glob.escape(path.name)}.*.tmp"):
        with contextlib.suppress(FileNotFoundError):
            if time.time() - old.stat().st_mtime > STALE_SECONDS:
                old.unlink()


@contextlib.contextmanager
def atomic_write(path, mode: str = "wb"):
    """Open a temporary file beside `path` for writing; on success it replaces `path`.

    On any exception (KeyboardInterrupt included) the temporary file is removed and `path`
    is left as it was; a temporary file that a kill left behind goes at the next write to the
    same path. The file gets the permissions a plain open() would give (umask). A missing
    folder raises FileNotFoundError naming `path`.
    """
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write {path}: the folder {path.parent} does not exist")
    remove_stale_temporaries(path)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, mode) as file:
            yield file
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
