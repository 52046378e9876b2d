"""The SYNTHETIC example set (``python -m naraehon_fit.synth``, ``naraehon-synth``): the public name of
:mod:`naraehon_fit.spectra.synth`, kept because the shipped synthetic files name it as their generator."""

from naraehon_fit.spectra.synth import *
from naraehon_fit.spectra.synth import __all__, main  # noqa: F401 (re-exported)

if __name__ == "__main__":
    raise SystemExit(main())
