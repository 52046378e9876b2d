"""The registry of transports: name -> :class:`~naraehon_fit.physics.transport.base.Transport` instance.

Every module of :mod:`naraehon_fit.physics.transport` is imported with the package (its ``__init__``), so that a
transport is registered by the ``@register`` on its class: adding a transport is adding one file.
"""

from __future__ import annotations

from naraehon_fit.errors import InputError
from naraehon_fit.physics.transport.base import Transport

__all__ = ["get_transport", "register", "transport_names"]

_TRANSPORTS: dict[str, Transport] = {}


def register(cls: type[Transport]) -> type[Transport]:
    """Class decorator: register one instance of ``cls`` under ``cls.name`` (a name may be registered once)."""
    if cls.name in _TRANSPORTS and type(_TRANSPORTS[cls.name]) is not cls:
        raise ValueError(
            f"transport {cls.name!r} is registered twice ({type(_TRANSPORTS[cls.name]).__name__}, {cls.__name__})"
        )
    _TRANSPORTS[cls.name] = cls()
    return cls


def transport_names() -> tuple[str, ...]:
    """The registered transport names, in registration order (that of the package's module names)."""
    return tuple(_TRANSPORTS)


def get_transport(transport: str | Transport, *, key: str = "model.transport") -> Transport:
    """The transport registered as ``transport`` (a transport object is returned as it is).

    Raises:
        InputError: naming ``key`` and the valid names when ``transport`` is not registered.
    """
    if isinstance(transport, Transport):
        return transport
    try:
        return _TRANSPORTS[transport]
    except KeyError:
        valid = ", ".join(repr(n) for n in _TRANSPORTS)
        raise InputError(f"transport {transport!r} is not known; valid values are {valid}", key=key) from None
