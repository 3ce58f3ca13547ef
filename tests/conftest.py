"""Shared test settings: one torch thread (2-core machine), headless rendering, the slow tests first,
SB3's default log folders inside a directory removed at the end."""

from __future__ import annotations

import os
import shutil
import tempfile

os.environ.setdefault("OMP_NUM_THREADS", "1")
# SB3 makes a log folder (``$TMPDIR/SB3-<date>``) for every learner without a logger of its own;
# the tests' go here (one per test process) instead of piling up in /tmp.
_SB3_LOGDIR = tempfile.mkdtemp(prefix="sb3-tests-")
os.environ["SB3_LOGDIR"] = _SB3_LOGDIR

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover - torch is a hard dependency
    pass


def pytest_collection_modifyitems(items: list) -> None:
    """Run the tests marked ``slow`` first (stable order otherwise): with ``pytest -n 2`` the
    long ones then overlap with the many short ones instead of running alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def pytest_unconfigure(config: object) -> None:
    """Remove the SB3 log folders of this test process."""
    shutil.rmtree(_SB3_LOGDIR, ignore_errors=True)
