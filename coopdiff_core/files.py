"""Writing files so that readers never see half of one."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

# The clone's root (bags/, out/ and ../shared beside it), for the tools that default to those folders.
REPOSITORY = Path(__file__).resolve().parents[1]


def write_atomic(path: str | Path, save) -> Path:
    """Call save(temporary path) in the target folder, then rename it to `path`.
    On failure the temporary is removed and `path` is untouched."""
    path = Path(path)
    # the temporary keeps the extension: matplotlib and Pillow pick the format from it
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    try:
        save(tmp)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes the file private; results are meant to be shared
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_atomic(path, lambda tmp: Path(tmp).write_text(text))
