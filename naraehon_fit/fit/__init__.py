"""The least-squares fit of one pigment's parameters to a series of measured spectra."""

from naraehon_fit.fit.core import (
    DESCRIPTIONS as DESCRIPTIONS,
    ETA_B_BOUNDS as ETA_B_BOUNDS,
    UNITS as UNITS,
    FitFailed as FitFailed,
    FitProblem as FitProblem,
    FitResult as FitResult,
    compare_laws as compare_laws,
    fit_pigment as fit_pigment,
    prepare as prepare,
)
from naraehon_fit.fit.core import _residual_function as residual_function  # (to be made public by the split)
from naraehon_fit.fit.options import FitOptions as FitOptions, ModelOptions as ModelOptions
from naraehon_fit.fit.predict import FittedModel as FittedModel, load_fit as load_fit, predict as predict
