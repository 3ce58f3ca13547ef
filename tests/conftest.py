"""Shared test settings: one torch thread (2-core machine), headless rendering, the slow tests first."""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

try:
    import torch

    torch.set_num_threads(1)
except ImportError:  # pragma: no cover - torch is a hard dependency
    pass


def pytest_collection_modifyitems(items: list) -> None:
    """Run the tests marked ``slow`` first (stable order otherwise): with ``pytest -n 2`` the
    long ones then overlap with the many short ones instead of running alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
