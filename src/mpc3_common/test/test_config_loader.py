"""The shared config loader (read_yaml, load_model): every failure is `file: key: reason`."""

from __future__ import annotations

from pathlib import Path

import pytest

from mpc3_common.config import ConfigError, config_dir, load_model, read_yaml, resolve_config_path
from mpc3_common.config.base import Length, StrictModel


class Inner(StrictModel):
    length: Length
    count: int = 1


class Outer(StrictModel):
    name: str
    inner: Inner


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "cfg.yaml"
    path.write_text(text)
    return path


def failure(path: Path, root_key: str | None = "thing") -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_model(path, Outer, root_key)
    assert info.value.file == str(path)
    return info.value


def test_valid_file(tmp_path):
    cfg = load_model(write(tmp_path, "thing:\n  name: a\n  inner: {length: 2}\n"), Outer, "thing")
    assert cfg.inner.length == 2.0
    assert cfg.inner.count == 1


def test_duplicate_key(tmp_path):
    path = write(tmp_path, "thing:\n  name: a\n  inner: {length: 1}\n  name: b\n")
    err = failure(path)
    assert err.key == "<yaml>"
    assert "duplicate key 'name'" in err.reason
    assert "line 4" in err.reason
    assert str(err).startswith(f"{path}: <yaml>: line 4")


def test_yaml_syntax_error_has_line_number(tmp_path):
    path = write(tmp_path, "thing:\n  name: a\n inner: 2\n")  # line 3 is indented wrongly
    err = failure(path)
    assert str(err).startswith(f"{path}: <yaml>: line 3, column 2: expected <block end>")


def test_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    err = failure(path)
    assert str(err) == f"{path}: <file>: file not found"


def test_unknown_key(tmp_path):
    err = failure(write(tmp_path, "thing:\n  name: a\n  inner: {length: 1, colour: red}\n"))
    assert (err.key, err.reason) == ("thing.inner.colour", "unknown key")
    err = failure(write(tmp_path, "thing:\n  name: a\n  inner: {length: 1}\nother: 1\n"))
    assert (err.key, err.reason) == ("other", "unknown key")


def test_missing_key(tmp_path):
    path = write(tmp_path, "thing:\n  inner: {length: 1}\n")
    err = failure(path)
    assert str(err) == f"{path}: thing.name: missing key"
    err = failure(write(tmp_path, "something_else: {}\n"))
    assert {p.key for p in err.problems} == {"something_else"}
    err = failure(write(tmp_path, "- 1\n- 2\n"))
    assert err.key == "<root>" and "'thing'" in err.reason


def test_wrong_type(tmp_path):
    err = failure(write(tmp_path, "thing:\n  name: a\n  inner: {length: 1, count: '3'}\n"))
    assert err.key == "thing.inner.count"
    assert err.reason.startswith("wrong type")
    assert "'3'" in err.reason
    err = failure(write(tmp_path, "thing:\n  name: 5\n  inner: {length: 1}\n"))
    assert err.key == "thing.name" and "wrong type" in err.reason


def test_negative_length(tmp_path):
    path = write(tmp_path, "thing:\n  name: a\n  inner: {length: -0.2}\n")
    err = failure(path)
    assert str(err) == f"{path}: thing.inner.length: Input should be greater than 0"


def test_every_problem_reported_one_per_line(tmp_path):
    path = write(tmp_path, "thing:\n  inner: {length: -1, extra: 2}\n")
    lines = str(failure(path)).splitlines()
    assert sorted(lines) == sorted([
        f"{path}: thing.name: missing key",
        f"{path}: thing.inner.length: Input should be greater than 0",
        f"{path}: thing.inner.extra: unknown key",
    ])


def test_read_yaml_and_paths(tmp_path):
    assert read_yaml(write(tmp_path, "a: [1, 2]\n")) == {"a": [1, 2]}
    assert (config_dir() / "networks" / "paper.yaml").is_file()
    assert resolve_config_path("networks/paper.yaml") == config_dir() / "networks" / "paper.yaml"
    assert resolve_config_path(tmp_path) == tmp_path
