"""The strict, frozen pydantic base of every options and config model (the one home of it).

Unknown keys are errors (``extra="forbid"``): a misspelt key in a config is reported with its key path instead of
being ignored. NaN and infinities are refused in every float (``.nan``/``.inf`` in a config are errors naming
the key). Models are frozen, so that typed options can be shared and hashed.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict

__all__ = ["StrictModel"]


class StrictModel(BaseModel):
    """A pydantic model that forbids unknown keys and is immutable after validation."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)
