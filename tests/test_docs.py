"""The README's config table is the config's defaults (so the docs cannot drift from the code)."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np
import pytest

from highway_lc_hrl.envs.config import LANE_CHANGE_KEYS

README = Path(__file__).resolve().parents[1] / "README.md"


def _table() -> dict[str, object]:
    rows = re.findall(r"^\| `(\w+)` \| `([^`]*)` \|", README.read_text(), flags=re.MULTILINE)
    return {key: ast.literal_eval(text) for key, text in rows}


def test_readme_lists_every_config_key() -> None:
    table = _table()
    missing = sorted(set(LANE_CHANGE_KEYS) - set(table))
    assert not missing, f"README config table misses {missing}"


@pytest.mark.parametrize("key", sorted(LANE_CHANGE_KEYS))
def test_readme_default_matches_code(key: str) -> None:
    documented = _table()[key]
    actual = LANE_CHANGE_KEYS[key]
    if isinstance(actual, list):
        assert np.allclose(documented, actual, atol=0.005), (key, documented, actual)  # type: ignore[arg-type]
    else:
        assert documented == actual, (key, documented, actual)


def test_readme_shows_the_bounds_of_every_top_level_key() -> None:
    from highway_lc_hrl.envs.config import BOUNDS

    text = README.read_text()
    for key, (low, high, unit) in BOUNDS.items():
        if "." in key or key not in LANE_CHANGE_KEYS:
            continue
        fmt = [f"{v:g}" if isinstance(v, float) else str(v) for v in (low, high)]
        row = next(line for line in text.splitlines() if line.startswith(f"| `{key}` |"))
        assert f"Allowed: [{fmt[0]}, {fmt[1]}] {unit}" in row, (key, row)
