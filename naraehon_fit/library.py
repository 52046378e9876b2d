"""The JSON parameter library of fitted pigments (``fit-pigment export``): ``naraehon_fit.library.load(path)``.

See :mod:`naraehon_fit.outputs.library` for what the file holds and its units; :class:`LibraryDocument` is the
typed document, from which the shipped JSON Schema is generated.
"""

from naraehon_fit.outputs.library import (
    SCHEMA_ID,
    SCHEMA_VERSION,
    GrainEntry,
    GrainRequest,
    Library,
    LibraryDocument,
    PigmentEntry,
    build_library,
    load,
    schema,
    validate,
    write_library,
)

__all__ = [
    "SCHEMA_ID",
    "SCHEMA_VERSION",
    "GrainEntry",
    "GrainRequest",
    "Library",
    "LibraryDocument",
    "PigmentEntry",
    "build_library",
    "load",
    "schema",
    "validate",
    "write_library",
]
