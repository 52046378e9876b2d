"""The SYNTHETIC example set (``python -m naraehon_fit.synth``, ``naraehon-synth``): the public name of
:mod:`naraehon_fit.spectra.synth`, kept because the shipped synthetic files name it as their generator."""

from naraehon_fit.spectra.synth import *  # noqa: F403 (the public names are the module's __all__)
from naraehon_fit.spectra.synth import __all__ as __all__
from naraehon_fit.spectra.synth import main

if __name__ == "__main__":
    raise SystemExit(main())
