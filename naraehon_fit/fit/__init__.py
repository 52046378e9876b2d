"""The least-squares fit of one pigment's parameters to a series of measured spectra.

* :mod:`.options`: the ``model:`` and ``fit:`` options; :mod:`.transforms`: the bounded reparametrisations and
  the B-spline basis; :mod:`.parametrisation`: theta <-> the physical parameters;
* :mod:`.problem`: the data on the fit grid and the residuals; :mod:`.start`: the data-driven start;
* :mod:`.solvers`: the registered least-squares solvers; :mod:`.solve`: the solve program;
* :mod:`.uncertainty`: the covariance and what the data determine; :mod:`.result`: the typed results;
* :mod:`.pipeline`: :func:`fit_pigment`; :mod:`.compare`: :func:`compare_laws`, :func:`compare_models`;
  :mod:`.predict`: a fit as a forward model;
* :mod:`.crossval`: :func:`cross_validate` (leave-one-out / k-fold); :mod:`.auto`: :func:`choose_model`, the
  automatic model choice;
* :mod:`.batch`: :func:`fit_many`, N series of one structure in one program (:mod:`.batching`: how).
"""

from naraehon_fit.errors import FitFailed
from naraehon_fit.fit.auto import ModelChoice, choose_model
from naraehon_fit.fit.batch import fit_many
from naraehon_fit.fit.compare import ModelScore, compare_laws, compare_models
from naraehon_fit.fit.crossval import CrossValidation, FoldPrediction, cross_validate
from naraehon_fit.fit.options import FitOptions, ModelOptions
from naraehon_fit.fit.parametrisation import DESCRIPTIONS, ETA_B_BOUNDS, UNITS, Parametrisation
from naraehon_fit.fit.pipeline import fit_pigment
from naraehon_fit.fit.predict import FittedModel, load_fit, predict
from naraehon_fit.fit.problem import FitProblem, fit_grid, prepare
from naraehon_fit.fit.result import FitResult, Quantity, RunReport, SolverReport
from naraehon_fit.fit.solve import residual_function

__all__ = [
    "DESCRIPTIONS",
    "ETA_B_BOUNDS",
    "UNITS",
    "CrossValidation",
    "FitFailed",
    "FitOptions",
    "FitProblem",
    "FitResult",
    "FittedModel",
    "FoldPrediction",
    "ModelChoice",
    "ModelOptions",
    "ModelScore",
    "Parametrisation",
    "Quantity",
    "RunReport",
    "SolverReport",
    "choose_model",
    "compare_laws",
    "compare_models",
    "cross_validate",
    "fit_grid",
    "fit_many",
    "fit_pigment",
    "load_fit",
    "predict",
    "prepare",
    "residual_function",
]
