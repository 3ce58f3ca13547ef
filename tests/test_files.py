"""highway_lc_hrl.files: one SHA-256 and one pretrained lookup for the package, train/ and evaluate/."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

import highway_lc_hrl
from highway_lc_hrl.files import pretrained_dir, pretrained_path, sha256
from highway_lc_hrl.hierarchy import HierarchicalAgent


def test_file_hash_is_the_sha256_of_its_bytes(tmp_path: Path) -> None:
    data = bytes(range(256)) * 1000  # larger than one read chunk
    (tmp_path / "model.zip").write_bytes(data)
    assert sha256(tmp_path / "model.zip") == hashlib.sha256(data).hexdigest()
    assert sha256(str(tmp_path / "model.zip")) == hashlib.sha256(data).hexdigest()


def test_directory_hash_sees_names_and_contents(tmp_path: Path) -> None:
    bundle = tmp_path / "bundle"
    (bundle / "logs").mkdir(parents=True)
    (bundle / "a.zip").write_bytes(b"a")
    (bundle / "logs" / "episodes.csv").write_bytes(b"t,r\n")
    first = sha256(bundle)
    (bundle / "a.zip").rename(bundle / "b.zip")
    renamed = sha256(bundle)
    (bundle / "b.zip").write_bytes(b"b")
    edited = sha256(bundle)
    assert len({first, renamed, edited}) == 3


def test_hash_of_a_missing_path_raises(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nope"):
        sha256(tmp_path / "nope")


def test_pretrained_lookup_is_the_package_directory() -> None:
    assert pretrained_dir() == Path(highway_lc_hrl.__file__).resolve().parent / "pretrained"
    assert (pretrained_path("hrl-v0") / "manifest.json").is_file()
    assert (pretrained_path("flat-dqn-v0") / "manifest.json").is_file()
    assert HierarchicalAgent.pretrained_path("hrl-v0") == pretrained_path("hrl-v0")  # delegates here


@pytest.mark.parametrize("bad", ["", "..", "../x", "a/b", "a\\b"])
def test_pretrained_path_rejects_paths(bad: str) -> None:
    with pytest.raises(ValueError, match="plain file or directory name"):
        pretrained_path(bad)
