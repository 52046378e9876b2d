"""The registry of grain laws: name -> :class:`~naraehon_fit.physics.grains.base.GrainLaw` instance.

Every module of :mod:`naraehon_fit.physics.grains` is imported when the package is (see its ``__init__``), so a
law is registered by the ``@register`` on its class: adding a law is adding one file.
"""

from __future__ import annotations

from naraehon_fit.errors import InputError
from naraehon_fit.physics.grains.base import GrainLaw

__all__ = ["get_law", "law_names", "register"]

_LAWS: dict[str, GrainLaw] = {}


def register(cls: type[GrainLaw]) -> type[GrainLaw]:
    """Class decorator: register one instance of ``cls`` under ``cls.name`` (a name may be registered once)."""
    if cls.name in _LAWS and type(_LAWS[cls.name]) is not cls:
        raise ValueError(
            f"grain law {cls.name!r} is registered twice ({type(_LAWS[cls.name]).__name__}, {cls.__name__})"
        )
    _LAWS[cls.name] = cls()
    return cls


def law_names() -> tuple[str, ...]:
    """The registered law names, in registration order (the order of ``--compare-laws``)."""
    return tuple(_LAWS)


def get_law(law: str | GrainLaw, *, key: str = "model.grain_law") -> GrainLaw:
    """The law registered as ``law`` (a law object is returned as it is).

    Raises:
        InputError: naming ``key`` and the valid names when ``law`` is not registered.
    """
    if isinstance(law, GrainLaw):
        return law
    try:
        return _LAWS[law]
    except KeyError:
        valid = ", ".join(repr(n) for n in _LAWS)
        raise InputError(f"grain law {law!r} is not known; valid values are {valid}", key=key) from None
