"""Training seeds in the report: the ``seed-<N>/`` bundles, the median-seed rule, the spread section.

``python -m evaluate.report --seed-bundles AGENT=DIR`` evaluates every ``DIR/seed-<N>/`` bundle (or
every finished trial's bundle of a sweep's directory ``DIR``) on the same seeds as the other cells;
this module finds them, tells which one the shipped bundle is and writes the section "Spread over
training seeds".
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

from evaluate.agents import AGENTS, PRETRAINED_BUNDLES
from evaluate.report_tables import rate_text

#: Where the report looks for training-seed bundles when ``--seed-bundles`` is not given.
DEFAULT_SEED_BUNDLES: dict[str, str] = {"hrl": "models/seeds/hrl", "td3": "models/seeds/td3"}
#: Agents that load a bundle, hence can be given training-seed bundles.
SEED_BUNDLE_AGENTS: tuple[str, ...] = tuple(a for a in AGENTS if a in PRETRAINED_BUNDLES)
SEED_PREFIX = "seed-"
#: The results table of a sweep's directory (``python -m train.sweep``).
SWEEP_RESULTS = "results.csv"
#: Seed agents that run another seed agent's bundles with a part of them fixed (``hrl-now``: the
#: decision held at "the gap beside, now"): their shipped bundle is that agent's, chosen by its rule,
#: and their section gives that agent's lead over them per seed (the ablation, paired by seed).
ABLATIONS: dict[str, str] = {"hrl-now": "hrl"}
#: How the shipped bundle is chosen among the training seeds (stated and checked in the document).
MEDIAN_SEED_RULE = "the shipped bundle is the median seed by nominal success"

_Key = TypeVar("_Key")


def seed_number(seed: int | str | Path) -> int | None:
    """The N of a training seed given as N, ``seed-<N>`` or a path ending in ``seed-<N>``
    (``None`` for another name)."""
    if isinstance(seed, int):
        return seed
    name = Path(seed).name
    digits = name[len(SEED_PREFIX) :]
    if name.startswith(SEED_PREFIX) and digits.isdigit():
        return int(digits)
    return None


def seed_bundles(directory: Path) -> dict[int, Path]:
    """The training-seed bundles of a directory, by seed N (ascending): its ``seed-<N>/``
    subdirectories with a ``manifest.json``, or, for a sweep's directory (``python -m train.sweep``,
    with a ``results.csv``), the bundles of its finished trials (:func:`sweep_bundles`).

    :raises ValueError: for a sweep whose trials are not one configuration over seeds.
    """
    if (directory / SWEEP_RESULTS).is_file():
        return sweep_bundles(directory)
    found = {}
    for child in directory.iterdir() if directory.is_dir() else ():
        n = seed_number(child)
        if n is not None and child.is_dir() and (child / "manifest.json").is_file():
            found[n] = child
    return dict(sorted(found.items()))


def sweep_bundles(directory: Path) -> dict[int, Path]:
    """The bundles of a sweep's finished trials by training seed: the ``model`` of each row of its
    ``results.csv`` with status ``final`` that is a bundle directory (a ``pipeline`` or ``decision``
    trial; a module trial's zip is not).

    :param directory: the sweep's directory (``runs/sweeps/<name>``).
    :raises ValueError: when the rows hold more than one configuration (``param:*`` values) or a
        seed twice: the report's seed columns are the spread of one configuration over seeds.
    """
    with (directory / SWEEP_RESULTS).open(newline="") as f:
        rows = [row for row in csv.DictReader(f) if row.get("status") == "final" and row.get("model")]
    found: dict[int, Path] = {}
    configurations = set()
    for row in rows:
        model = Path(row["model"])
        model = model if model.is_absolute() else directory / model
        if not (model / "manifest.json").is_file():
            continue
        configurations.add(tuple(sorted((k, v) for k, v in row.items() if k.startswith("param:"))))
        seed = int(row["seed"])
        if seed in found:
            raise ValueError(f"sweep {str(directory)!r}: seed {seed} has two finished bundles")
        found[seed] = model
    if len(configurations) > 1:
        raise ValueError(
            f"sweep {str(directory)!r} holds {len(configurations)} configurations; the report's seed "
            "columns take one configuration over seeds (a seeds sweep such as train/sweeps/seeds.yml)"
        )
    return dict(sorted(found.items()))


def median_seed(success: Mapping[_Key, float]) -> _Key:
    """The median training seed by nominal success (the rule of :data:`MEDIAN_SEED_RULE`).

    The seeds sorted by (success, seed number); the middle one, the lower of the two middle ones for
    an even count (of two equally central seeds, the worse is the honest one to ship).

    :param success: nominal lane-change success rate of each seed, keyed by seed number, ``seed-<N>``
        name or seed directory.
    :return: the key of the median seed.
    :raises ValueError: for no seeds or a success rate that is not a finite number.
    """
    if not success:
        raise ValueError("median_seed needs at least one seed")
    for key, value in success.items():
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise ValueError(f"success rate of seed {key!r} must be a finite number, got {value!r}")

    def order(key: _Key) -> tuple[float, int, str]:
        n = seed_number(key) if isinstance(key, int | str | Path) else None
        return (float(success[key]), -1 if n is None else n, str(key))

    ranked = sorted(success, key=order)
    return ranked[(len(ranked) - 1) // 2]


def _part_checksums(manifest: Mapping[str, Any]) -> dict[str, str]:
    return {part: str(entry.get("sha256")) for part, entry in manifest.get("parts", {}).items()}


def shipped_seed(shipped: Path, seeds: Mapping[int, Path]) -> tuple[int | None, str]:
    """Which training seed the shipped bundle is: the seed bundle with the same model files (the
    SHA-256 of every part in the manifests), else the one whose metadata names the same training
    ``seed``.

    :param shipped: the shipped bundle directory.
    :param seeds: the seed bundles, by seed number.
    :return: ``(N, how it was matched)``, or ``(None, why not)``.
    """
    from highway_lc_hrl.hierarchy import HierarchicalAgent

    try:
        reference = HierarchicalAgent.read_manifest(shipped)
    except ValueError as exc:
        return None, f"the shipped bundle cannot be read ({exc})"
    parts = _part_checksums(reference)
    seed = reference.get("metadata", {}).get("seed")
    by_metadata = None
    for n, path in seeds.items():
        try:
            manifest = HierarchicalAgent.read_manifest(path)
        except ValueError:
            continue
        if _part_checksums(manifest) == parts:
            return n, "same model files: SHA-256 of every part"
        if by_metadata is None and seed is not None and manifest.get("metadata", {}).get("seed") == seed:
            by_metadata = n
    if by_metadata is not None:
        return by_metadata, f"same training seed in the metadata ({seed}), other model files"
    return None, f"none of the seed bundles (model files and metadata seed {json.dumps(seed)} differ)"


def parse_seed_bundles(values: Sequence[str] | None) -> tuple[dict[str, Path], bool]:
    """The ``--seed-bundles`` option: ``{agent: directory}`` and whether it was given.

    :param values: ``AGENT=DIR`` strings; ``None`` for the defaults (:data:`DEFAULT_SEED_BUNDLES`,
        those whose directory exists).
    :raises ValueError: for a malformed value, an agent that loads no bundle, or an agent twice.
    """
    if values is None:
        return {a: Path(d) for a, d in DEFAULT_SEED_BUNDLES.items() if Path(d).is_dir()}, False
    result: dict[str, Path] = {}
    for value in values:
        agent, sep, directory = value.partition("=")
        if not sep or not agent or not directory:
            raise ValueError(f"--seed-bundles takes AGENT=DIR, got {value!r}")
        if agent not in SEED_BUNDLE_AGENTS:
            raise ValueError(
                f"--seed-bundles: agent {agent!r} loads no bundle; choose from {list(SEED_BUNDLE_AGENTS)}"
            )
        if agent in result:
            raise ValueError(f"--seed-bundles: agent {agent!r} given twice")
        result[agent] = Path(directory)
    return result, True


class SeedSet(NamedTuple):
    """The training-seed bundles of one agent and their evaluations.

    :param directory: the directory of the ``seed-<N>/`` bundles.
    :param bundles: the bundle of each seed number.
    :param shipped: the shipped bundle's path.
    :param shipped_seed: the seed number of the shipped bundle (``None``: none of them).
    :param shipped_how: how it was matched, or why none was.
    :param cells: ``(seed number, scenario) -> metrics.json`` content.
    """

    directory: str
    bundles: Mapping[int, Path]
    shipped: str
    shipped_seed: int | None
    shipped_how: str
    cells: Mapping[tuple[int, str], Mapping[str, Any]]


def _spread(values: Sequence[float]) -> str:
    """``mean [min, max]`` of rates, in percent."""
    if not values:
        return "n/a"
    mean = sum(values) / len(values)
    return f"{100 * mean:.1f} [{100 * min(values):.1f}, {100 * max(values):.1f}]"


def seed_spread_lines(
    seed_sets: Mapping[str, SeedSet], scenarios: Sequence[str], episodes: int, first_seed: int, cache: str
) -> list[str]:
    """The document's section "Spread over training seeds" (markdown lines; empty without seeds)."""
    if not seed_sets:
        return []
    out = [
        "## Spread over training seeds",
        "",
        "One bundle per training seed (`DIR/seed-<N>/`, each trained like the shipped one, with "
        f"`--seed N`), each evaluated for {episodes} episodes per scenario with the same evaluation seeds "
        f"as the cells above ({first_seed} + i); cells under `{cache}/seeds/<agent>/seed-<N>/<scenario>/`. "
        "Rates in percent: mean over the seeds [min, max], then each seed with its 95 % Wilson interval. "
        f"Rule: {MEDIAN_SEED_RULE} (the lower of the two middle seeds for an even count; ties by seed "
        "number).",
        "",
    ]
    for agent, seeds in seed_sets.items():
        numbers = list(seeds.bundles)
        out += [
            f"### `{agent}`: {len(numbers)} training seeds (`{seeds.directory}`)",
            "",
        ]
        shipped = (
            f"`{SEED_PREFIX}{seeds.shipped_seed}` ({seeds.shipped_how})"
            if seeds.shipped_seed is not None
            else seeds.shipped_how
        )
        line = f"Shipped bundle `{seeds.shipped}`: {shipped}."
        success = {n: _success(seeds, n, "nominal") for n in numbers if (n, "nominal") in seeds.cells}
        base = ABLATIONS.get(agent)
        if base not in seed_sets:
            base = None
        if base is not None:
            line += f" The ablation of `{base}`'s seed bundles: the shipped seed is `{base}`'s"
            line += ", by its rule (above)."
        elif success and all(v is not None for v in success.values()):
            median = median_seed(success)
            if seeds.shipped_seed == median:
                verdict = "the rule holds."
            elif seeds.shipped_seed in success and success[seeds.shipped_seed] == success[median]:
                verdict = "the rule holds (the shipped seed ties with it)."
            else:
                verdict = "**the rule does not hold**."
            line += (
                f" Median seed by nominal success: `{SEED_PREFIX}{median}` ({100 * success[median]:.1f} %); "
                + verdict
            )
        else:
            line += " Median seed by nominal success: n/a (`nominal` not evaluated)."
        out += [line, "", "| scenario | seed | success % | collision % |", "|---|---|---|---|"]
        for scenario in scenarios:
            cells = {n: seeds.cells[(n, scenario)] for n in numbers if (n, scenario) in seeds.cells}
            if not cells:
                continue
            rates = {
                metric: [
                    float(d["summary"]["metrics"][metric]["estimate"])
                    for d in cells.values()
                    if d["summary"]["metrics"][metric]["estimate"] is not None
                ]
                for metric in ("lane_change_success_rate", "collision_rate")
            }
            out.append(
                f"| `{scenario}` | mean [min, max] over {len(cells)} | "
                f"{_spread(rates['lane_change_success_rate'])} | {_spread(rates['collision_rate'])} |"
            )
            for n, data in cells.items():
                metrics = data["summary"]["metrics"]
                label = f"`{SEED_PREFIX}{n}`" + (" (shipped)" if n == seeds.shipped_seed else "")
                out.append(
                    f"| | {label} | {rate_text(metrics['lane_change_success_rate'])} | "
                    f"{rate_text(metrics['collision_rate'])} |"
                )
        if base is not None:
            out += ["", *_lead_lines(base, seed_sets[base], agent, seeds, scenarios)]
        out.append("")
    return out


def _success(seeds: SeedSet, n: int, scenario: str) -> float | None:
    """Seed ``n``'s lane-change success rate on ``scenario`` (None: not evaluated or no estimate)."""
    cell = seeds.cells.get((n, scenario))
    value = None if cell is None else cell["summary"]["metrics"]["lane_change_success_rate"]["estimate"]
    return None if value is None else float(value)


def _lead_lines(
    base: str, ours: SeedSet, ablation: str, theirs: SeedSet, scenarios: Sequence[str]
) -> list[str]:
    """``base``'s success minus its ablation's, per seed and scenario [points], where both ran."""
    out = [
        f"`{base}` minus `{ablation}`, lane-change success [points], the same seed's bundle and evaluation "
        "seeds (paired by seed):",
        "",
    ]
    for scenario in scenarios:
        leads = {}
        for n in ours.bundles:
            a, b = _success(ours, n, scenario), _success(theirs, n, scenario)
            if a is not None and b is not None:
                leads[n] = 100 * (a - b)
        if leads:
            per = ", ".join(f"`{SEED_PREFIX}{n}` {v:+.1f}" for n, v in leads.items())
            mean = sum(leads.values()) / len(leads)
            low, high = min(leads.values()), max(leads.values())
            out.append(f"- `{scenario}`: mean {mean:+.1f} [{low:+.1f}, {high:+.1f}]; {per}")
    return out
