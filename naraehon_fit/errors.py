"""The package's exceptions and warnings: one public hierarchy (``naraehon_fit.InputError`` and friends).

::

    NaraehonError                 base of every error the package raises on purpose
    ├── InputError (ValueError)   bad input the user must fix: names the file, line and key (CLI exit status 2)
    └── FitFailed (RuntimeError)  the least-squares solver did not converge (CLI exit status 1)
    InputWarning (UserWarning)    input was usable after dropping something
    FitWarning (UserWarning)      a fit's result needs attention (a parameter ended at a bound of its range)

``InputError`` stays a ``ValueError`` and ``FitFailed`` a ``RuntimeError``, so that code catching the built-in
exceptions keeps working. A posterior that stops at its step cap before converging is not an exception: its
:class:`~naraehon_fit.PosteriorResult` says so (``converged``) and the command line exits with status 3 after
writing everything.
"""

from __future__ import annotations

__all__ = ["FitFailed", "FitWarning", "InputError", "InputWarning", "NaraehonError"]


class NaraehonError(Exception):
    """Base of the package's errors: ``except naraehon_fit.NaraehonError`` catches every one it raises on purpose."""


class InputError(NaraehonError, ValueError):
    """Bad input: a file, line, column, config key or parameter that the user must fix.

    The message names where the problem is (``file``, ``line``, ``key``) and what would be valid.

    **Arguments:**

    - ``message``: what is wrong and what would be valid.
    - ``file``, ``line``: where (``line`` 1-based); ``key``: the config key path or option (``measurements[2].colum``).
    """

    def __init__(self, message: str, *, file: str | None = None, line: int | None = None, key: str | None = None):
        where = []
        if file is not None:
            where.append(str(file) + (f":{line}" if line is not None else ""))
        elif line is not None:
            where.append(f"line {line}")
        if key is not None:
            where.append(f"key '{key}'")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + message)
        self.file = file
        self.line = line
        self.key = key


class FitFailed(NaraehonError, RuntimeError):
    """The solver did not converge (CLI exit status 1). Carries the solver's status message.

    **Arguments:**

    - ``message``: what failed.
    - ``status``: the solver's status message; ``steps``: the steps it took.
    """

    def __init__(self, message: str, *, status: str = "", steps: int | None = None):
        super().__init__(message)
        self.status = status
        self.steps = steps


class InputWarning(UserWarning):
    """Input was usable after dropping something (empty cells outside the fit range, overlapping bands)."""


class FitWarning(NaraehonError, UserWarning):
    """A fit's result needs attention: a parameter ended at a bound of its range where no physical limit lies
    (the bound, not the data, decided its value; fit.json lists it under ``warnings``)."""
