"""Read a YAML config file into a schema model, turning every failure into a ConfigError(file, key, reason)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, TypeVar

import yaml
from pydantic import BaseModel, ValidationError

from .errors import ConfigError, ConfigProblem

M = TypeVar("M", bound=BaseModel)

_PACKAGE = "mpc3_common"


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a mapping key given twice (PyYAML silently keeps the last one)."""


def _construct_unique_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False) -> Any:
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_unique_mapping)


def read_yaml(path: str | os.PathLike[str]) -> Any:
    """Parse a YAML file; a missing, unreadable or malformed file raises ConfigError."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError.single(str(path), "<file>", "file not found") from None
    except OSError as exc:
        raise ConfigError.single(str(path), "<file>", f"cannot read: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError.single(str(path), "<file>", f"not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError.single(str(path), "<yaml>", f"{where}{problem}") from None


def _dotted(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<root>"


def _reason(error: dict[str, Any]) -> str:
    kind = error["type"]
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "missing key"
    msg = error["msg"]
    if kind.endswith("_type") or kind.endswith("_parsing"):
        return f"wrong type ({msg.lower()}; got {type(error.get('input')).__name__} {error.get('input')!r})"
    return msg.removeprefix("Value error, ")


def validation_problems(exc: ValidationError, prefix: tuple[Any, ...] = ()) -> list[ConfigProblem]:
    """One ConfigProblem per pydantic error, keys as dotted paths."""
    return [ConfigProblem(_dotted(prefix + tuple(e["loc"])), _reason(e)) for e in exc.errors()]


def load_model(path: str | os.PathLike[str], model: type[M], root_key: str | None = None) -> M:
    """Read `path` and validate it against `model` (under the top-level `root_key` when given)."""
    data = read_yaml(path)
    if root_key is not None:
        if not isinstance(data, dict):
            raise ConfigError.single(str(path), "<root>", f"expected a mapping with the key {root_key!r}")
        extra = sorted(set(data) - {root_key})
        if extra:
            raise ConfigError(str(path), [ConfigProblem(str(k), "unknown key") for k in extra])
        if root_key not in data:
            raise ConfigError.single(str(path), root_key, "missing key")
        data = data[root_key]
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(str(path), validation_problems(exc, (root_key,) if root_key else ())) from None


def config_dir() -> Path:
    """The shared config/ tree: the installed share/mpc3_common/config when the workspace is sourced, else the
    repo's."""
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        candidate = Path(prefix) / "share" / _PACKAGE / "config"
        if candidate.is_dir():
            return candidate
    repo = Path(__file__).resolve().parents[4] / "config"
    if repo.is_dir():
        return repo
    raise FileNotFoundError("no config/ directory: source the workspace (install/setup.bash) or run from the repo")


def resolve_config_path(path: str | os.PathLike[str]) -> Path:
    """An absolute path as is; a relative one first against the cwd, then against config_dir()."""
    p = Path(path)
    if p.is_absolute() or p.exists():
        return p
    return config_dir() / p
