"""naraehon_fit: differentiable inverse rendering of mineral-pigment layers (iwa-enogu) in JAX.

The model is that of MODEL.md: a Jensen 2001 dipole under a Torrance--Sparrow rough boundary (Donner & Jensen
2005), with the grain-size extensions of the paper. The layers of the package (docs/architecture.md):
:mod:`~naraehon_fit.physics` (the model), :mod:`~naraehon_fit.spectra` (measurements), :mod:`~naraehon_fit.fit`
(least squares), :mod:`~naraehon_fit.posterior` (sampling), :mod:`~naraehon_fit.outputs` (fit.json, colour,
libraries, renderer exports), :mod:`~naraehon_fit.config` and the command line.

Importing the package turns on JAX's float64 (``jax_enable_x64``), a documented decision
(docs/architecture.md, "float64 on import"): a fit's covariance and the ρ_dt table's 1e-8 accuracy need it. Set
``NARAEHON_FIT_X64=0`` before the import to leave JAX's default; float32 inputs are computed in float32 either way.
"""

import os as _os

import jax as _jax

if _os.environ.get("NARAEHON_FIT_X64", "1") != "0":
    _jax.config.update("jax_enable_x64", True)

from naraehon_fit import optics as optics
from naraehon_fit.config import Config as Config, load_config as load_config
from naraehon_fit.errors import (
    FitFailed as FitFailed,
    InputError as InputError,
    InputWarning as InputWarning,
    NaraehonError as NaraehonError,
)
from naraehon_fit.fit import (
    FitOptions as FitOptions,
    FitResult as FitResult,
    FittedModel as FittedModel,
    ModelOptions as ModelOptions,
    compare_laws as compare_laws,
    fit_many as fit_many,
    fit_pigment as fit_pigment,
    load_fit as load_fit,
    predict as predict,
)
from naraehon_fit.outputs.colour import delta_e2000 as delta_e2000
from naraehon_fit.outputs.save import export as export, save_fit as save_fit
from naraehon_fit.physics import (
    Geometry as Geometry,
    reflectance_components as reflectance_components,
    reflectance_factor as reflectance_factor,
)
from naraehon_fit.physics.grains import (
    darkening_factor as darkening_factor,
    grain_size_table as grain_size_table,
    grain_size_um as grain_size_um,
    roughness_from_grain as roughness_from_grain,
)
from naraehon_fit.posterior import (
    PosteriorOptions as PosteriorOptions,
    PosteriorResult as PosteriorResult,
    sample_posterior as sample_posterior,
    write_corner as write_corner,
)
from naraehon_fit.spectra import (
    Measurement as Measurement,
    Provenance as Provenance,
    read_measurement as read_measurement,
)
from naraehon_fit.version import __version__ as __version__

__all__ = [
    "Config",
    "FitFailed",
    "FitOptions",
    "FitResult",
    "FittedModel",
    "Geometry",
    "InputError",
    "InputWarning",
    "Measurement",
    "ModelOptions",
    "NaraehonError",
    "PosteriorOptions",
    "PosteriorResult",
    "Provenance",
    "__version__",
    "compare_laws",
    "darkening_factor",
    "delta_e2000",
    "export",
    "fit_many",
    "fit_pigment",
    "grain_size_table",
    "grain_size_um",
    "load_config",
    "load_fit",
    "optics",
    "predict",
    "read_measurement",
    "reflectance_components",
    "reflectance_factor",
    "roughness_from_grain",
    "sample_posterior",
    "save_fit",
    "write_corner",
]


def __getattr__(name: str) -> object:
    # `naraehon_fit.library` and `naraehon_fit.synth` import jsonschema, colour-science and OpenEXR: they load on
    # first use (measured in tests/outputs/test_api.py: `import naraehon_fit` loads none of them).
    if name in ("library", "synth"):
        import importlib

        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
