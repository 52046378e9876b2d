"""Options of the model and of the fit, as they appear under ``model:`` and ``fit:`` in a config file.

Unknown keys are errors (``extra="forbid"``)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["ModelOptions", "FitOptions", "WavelengthGrid"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ModelOptions(_Strict):
    grain_law: Literal["paper", "power", "scattering"] = "paper"
    beckmann_normalization: Literal["unit", "paper"] = "unit"


class WavelengthGrid(_Strict):
    """The fit grid, nm: start, stop (inclusive) and step."""

    start: float = Field(gt=0)
    stop: float = Field(gt=0)
    step: float = Field(gt=0)

    @model_validator(mode="after")
    def _ordered(self):
        if not self.stop > self.start:
            raise ValueError(f"stop ({self.stop} nm) must be greater than start ({self.start} nm)")
        return self


class FitOptions(_Strict):
    wavelength_nm: WavelengthGrid = WavelengthGrid(start=400.0, stop=700.0, step=10.0)
