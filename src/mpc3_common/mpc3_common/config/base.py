"""Base class of every config schema: unknown keys, wrong types and coercions are all errors."""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field


class StrictModel(BaseModel):
    """A config mapping: every key declared, no extra keys, no silent type coercion (`"1"` is not 1.0)."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


# Strict mode refuses ints for floats by default; YAML writers type `1` for 1.0, so lengths accept both.
Length = Annotated[float, Field(gt=0.0, allow_inf_nan=False, strict=False)]  # m, > 0
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False, strict=False)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False, strict=False)]
Finite = Annotated[float, Field(allow_inf_nan=False, strict=False)]
