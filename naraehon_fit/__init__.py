"""naraehon_fit: differentiable inverse rendering of mineral-pigment layers (iwa-enogu) in JAX.

The model is that of MODEL.md: a Jensen 2001 dipole under a Torrance--Sparrow rough boundary (Donner & Jensen
2005), with the grain-size extensions of the paper. float64 is enabled on import (scientific default);
float32 inputs stay float32.
"""

import os as _os

import jax as _jax

if _os.environ.get("NARAEHON_FIT_X64", "1") != "0":
    _jax.config.update("jax_enable_x64", True)

from naraehon_fit import optics as optics
from naraehon_fit.physics.geometry import Geometry as Geometry
from naraehon_fit.physics.grains import (
    darkening_factor as darkening_factor,
    grain_size_table as grain_size_table,
    grain_size_um as grain_size_um,
    roughness_from_grain as roughness_from_grain,
)
from naraehon_fit.errors import (
    FitFailed as FitFailed,
    InputError as InputError,
    InputWarning as InputWarning,
    NaraehonError as NaraehonError,
)
from naraehon_fit.spectra.measurement import Measurement as Measurement, Provenance as Provenance
from naraehon_fit.spectra.readers import read_measurement as read_measurement
from naraehon_fit.config import Config as Config, load_config as load_config
from naraehon_fit.posterior import PosteriorResult as PosteriorResult, sample_posterior as sample_posterior
from naraehon_fit.posterior.options import PosteriorOptions as PosteriorOptions
from naraehon_fit.physics.reflectance import reflectance_components as reflectance_components, reflectance_factor as reflectance_factor
from naraehon_fit.fit import (
    FitResult as FitResult,
    compare_laws as compare_laws,
    fit_pigment as fit_pigment,
)
from naraehon_fit.fit.predict import FittedModel as FittedModel, load_fit as load_fit, predict as predict
from naraehon_fit.fit.options import FitOptions as FitOptions, ModelOptions as ModelOptions
from naraehon_fit.posterior import write_corner as write_corner
from naraehon_fit.outputs.colour import delta_e2000 as delta_e2000
from naraehon_fit.outputs.save import export as export, save_fit as save_fit

from naraehon_fit.version import __version__ as __version__


def __getattr__(name):
    # Submodules with heavy dependencies (jsonschema, colour-science, OpenEXR) load on first use, so that
    # `import naraehon_fit` stays fast: `naraehon_fit.library.load(...)` works without an explicit import.
    lazy = {"library": "library", "synth": "synth"}
    if name in lazy:
        import importlib

        return importlib.import_module(f"{__name__}.{lazy[name]}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
