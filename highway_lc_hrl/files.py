"""File helpers shared by the package, the training scripts and the evaluation: hashes and lookups.

- :func:`sha256`: the SHA-256 of a file, or of a directory's files (a bundle).
- :func:`pretrained_dir`, :func:`pretrained_path`: where the shipped models live
  (``highway_lc_hrl/pretrained``).
"""

from __future__ import annotations

import hashlib
from importlib import resources
from pathlib import Path

_CHUNK = 1 << 16  # [bytes] read at a time, so that a large model is never held in memory whole


def sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file, or of a directory's files.

    A directory hashes each file below it in sorted order, the relative path (POSIX, UTF-8) then the
    contents, so that renaming, adding, removing or editing any file changes the digest.

    :param path: a file or a directory.
    :raises FileNotFoundError: when ``path`` is neither.
    """
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.rglob("*") if p.is_file())
    elif path.is_file():
        files = [path]
    else:
        raise FileNotFoundError(f"sha256: {str(path)!r} is neither a file nor a directory")
    digest = hashlib.sha256()
    for file in files:
        if file != path:
            digest.update(str(file.relative_to(path).as_posix()).encode())
        with file.open("rb") as f:
            for chunk in iter(lambda: f.read(_CHUNK), b""):
                digest.update(chunk)
    return digest.hexdigest()


def pretrained_dir() -> Path:
    """``highway_lc_hrl/pretrained``: the directory of the shipped models (bundles and zips)."""
    return Path(str(resources.files("highway_lc_hrl") / "pretrained"))


def pretrained_path(name: str) -> Path:
    """Path of a shipped model: a bundle directory (``hrl-v0``) or a file (``flat-dqn-v0.zip``).

    :param name: file or directory name inside :func:`pretrained_dir`; no path separators.
    :raises ValueError: for an empty name or one with a path separator or ``..``.
    """
    if not isinstance(name, str) or not name or "/" in name or "\\" in name or name in (".", ".."):
        raise ValueError(f"pretrained name must be a plain file or directory name, got {name!r}")
    return pretrained_dir() / name
