"""Shared command-line plumbing: one clear error line and exit code 2 on bad input."""

from __future__ import annotations

import os
import sys
from pathlib import Path


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


def writable_dir(path: str | Path) -> Path:
    """Create `path` if needed and check it can be written; fail clearly if not."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        fail(f"{path}: cannot create output directory ({exc.strerror})")
    if not os.access(path, os.W_OK | os.X_OK):
        fail(f"{path}: output directory is not writable")
    return path
