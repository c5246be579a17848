"""A study's grid (config/studies/*.yaml) as runs: every combination of its axes' values, each repeated, each run
with an id that comes from its parameters alone (pure: no I/O)."""

from __future__ import annotations

import hashlib
import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .config.study import StudyConfig


@dataclass(frozen=True)
class StudyRun:
    """One point of the grid (and one repeat of it)."""

    id: str
    params: dict[str, Any]          # axis -> value, the repeat's orientation offset included ("repeat", "d_mu_deg")

    @property
    def label(self) -> str:
        return ", ".join(f"{k} = {v}" for k, v in self.params.items())


def run_id(study: str, params: Mapping[str, Any]) -> str:
    """`<study>-<10 hex digits>`: the digest of the parameters' canonical JSON, the same on every machine."""
    digest = hashlib.sha256(json.dumps(params, sort_keys=True, default=str).encode()).hexdigest()[:10]
    return f"{study}-{digest}"


def expand(study: StudyConfig) -> list[StudyRun]:
    """Every combination of the axes' values, each `repeats.count` times; the first axis varies slowest."""
    axes = study.swept()
    rep = study.repeats
    runs = []
    for combo in itertools.product(*(values for _, values in axes)):
        for k in range(rep.count):
            params = dict(zip((name for name, _ in axes), combo, strict=True))
            if rep.count > 1:
                params["repeat"] = k
                params["d_mu_deg"] = round((k - (rep.count - 1) / 2.0) * rep.orientation_step_deg, 9)
            runs.append(StudyRun(run_id(study.name, params), params))
    return runs
