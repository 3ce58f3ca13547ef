"""File helpers shared by the package, the training scripts and the evaluation: hashes and lookups.

- :func:`sha256`: the SHA-256 of a file, or of a directory's files (a bundle).
- :func:`pretrained_dir`, :func:`pretrained_path`: where the shipped models live
  (``highway_lc_hrl/pretrained``).
- :func:`prepare_output_dir`: an output directory checked writable before any episode runs.
- :func:`write_mp4`: RGB frames to an mp4, every frame exactly once.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Iterable, Sequence
from importlib import resources
from pathlib import Path

import numpy as np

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
        return sha256_of_files(
            (f.relative_to(path).as_posix(), f) for f in sorted(path.rglob("*")) if f.is_file()
        )
    if path.is_file():
        return sha256_of_files([(None, path)])
    raise FileNotFoundError(f"sha256: {str(path)!r} is neither a file nor a directory")


def sha256_of_files(files: Iterable[tuple[str | None, Path]]) -> str:
    """Hex SHA-256 of named files, in the order given: each name (UTF-8; ``None``: none) then the
    file's contents, read in chunks.

    :param files: (name, path) pairs.
    """
    digest = hashlib.sha256()
    for name, file in files:
        if name is not None:
            digest.update(name.encode())
        with file.open("rb") as f:
            for chunk in iter(lambda: f.read(_CHUNK), b""):
                digest.update(chunk)
    return digest.hexdigest()


def pretrained_dir() -> Path:
    """``highway_lc_hrl/pretrained``: the directory of the shipped models (one bundle directory each)."""
    return Path(str(resources.files("highway_lc_hrl") / "pretrained"))


def pretrained_path(name: str) -> Path:
    """Path of a shipped model: a bundle directory (``hrl-v0``, ``flat-dqn-v0``).

    :param name: a bundle directory (or file) name inside :func:`pretrained_dir`; no path separators.
    :raises ValueError: for an empty name or one with a path separator or ``..``.
    """
    if not isinstance(name, str) or not name or "/" in name or "\\" in name or name in (".", ".."):
        raise ValueError(f"pretrained name must be a plain file or directory name, got {name!r}")
    return pretrained_dir() / name


def prepare_output_dir(out_dir: str | os.PathLike[str]) -> Path:
    """Create ``out_dir`` if needed and check that files can be written in it, before any episode runs.

    :param out_dir: the output directory.
    :return: it, as a ``Path``.
    :raises ValueError: for an empty path, a path naming an existing file, or a directory that cannot
        be created or written to; the message names the path and the reason.
    """
    if isinstance(out_dir, bool) or not isinstance(out_dir, str | os.PathLike):
        raise ValueError(f"out_dir must be a path (str or os.PathLike), got {out_dir!r}")
    text = os.fspath(out_dir)
    if not isinstance(text, str) or not text.strip():
        raise ValueError(f"out_dir must be a non-empty directory path, got {out_dir!r}")
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise ValueError(f"out_dir {text!r} exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise ValueError(f"out_dir {text!r} cannot be written to: {exc.strerror or exc}") from exc
    return path


def write_mp4(
    frames: Sequence[np.ndarray], path: str | os.PathLike[str], fps: float, progress_bar: bool = False
) -> Path:
    """Write RGB frames to an H.264 mp4 with moviepy, every frame exactly once.

    moviepy's ``ImageSequenceClip(frames, fps).write_videofile`` alone writes
    ``int(duration * fps)`` frames with ``duration`` a float sum of ``1 / fps`` terms, which drops
    the last frame for some lengths (31 frames at 15 fps give 30); half a frame of slack on the
    duration makes it exactly ``len(frames)``.

    :param frames: ``(height, width, 3)`` ``uint8`` arrays, all of the same shape (even sizes give
        the widely playable yuv420p; odd ones make ffmpeg fall back to yuv444p).
    :param path: the file to write (replaced if it exists).
    :param fps: frames per second [1/s], > 0.
    :param progress_bar: show moviepy's progress bar.
    :return: the path written.
    """
    from moviepy.video.io.ImageSequenceClip import ImageSequenceClip

    if not frames:
        raise ValueError("no frame to write")
    if not fps > 0:
        raise ValueError(f"fps must be > 0, got {fps!r}")
    clip = ImageSequenceClip(list(frames), fps=fps)
    clip = clip.with_duration((len(frames) + 0.5) / fps)
    try:
        clip.write_videofile(
            os.fspath(path), fps=fps, codec="libx264", audio=False, logger="bar" if progress_bar else None
        )
    finally:
        clip.close()
    return Path(path)
