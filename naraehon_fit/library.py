"""The JSON parameter library of fitted pigments (``fit-pigment export``): ``naraehon_fit.library.load(path)``.

See :mod:`naraehon_fit.outputs.library` for what the file holds and its units.
"""

from naraehon_fit.outputs.library import (
    SCHEMA_ID as SCHEMA_ID,
    SCHEMA_VERSION as SCHEMA_VERSION,
    GrainRequest as GrainRequest,
    Library as Library,
    build_library as build_library,
    load as load,
    schema as schema,
    validate as validate,
    write_library as write_library,
)
