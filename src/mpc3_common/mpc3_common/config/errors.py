"""The one error type of the config loader: which file, which key, and why."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ConfigProblem:
    """One thing wrong with a config file. `key` is a dotted path (`sections[2].radius`) or `<file>`/`<yaml>`."""

    key: str
    reason: str


class ConfigError(Exception):
    """A config file that cannot be used. str() gives one `file: key: reason` line per problem."""

    def __init__(self, file: str, problems: list[ConfigProblem] | ConfigProblem):
        self.file = str(file)
        self.problems = [problems] if isinstance(problems, ConfigProblem) else list(problems)
        if not self.problems:
            raise ValueError("ConfigError needs at least one problem")
        super().__init__(str(self))

    @classmethod
    def single(cls, file: str, key: str, reason: str) -> ConfigError:
        return cls(file, ConfigProblem(key, reason))

    @property
    def key(self) -> str:
        return self.problems[0].key

    @property
    def reason(self) -> str:
        return self.problems[0].reason

    def __str__(self) -> str:
        return "\n".join(f"{self.file}: {p.key}: {p.reason}" for p in self.problems)
