"""The JSON parameter library of fitted pigments: the typed document (:mod:`.model`) and how it is built from
fits (:mod:`.build`)."""

from naraehon_fit.outputs.library.build import (
    COLOUR_MODES as COLOUR_MODES,
    RGB_METHOD as RGB_METHOD,
    build_document as build_document,
    build_library as build_library,
    grain_table as grain_table,
    pigment_entry as pigment_entry,
    write_library as write_library,
)
from naraehon_fit.outputs.library.model import (
    CONVENTIONS as CONVENTIONS,
    SCHEMA_ID as SCHEMA_ID,
    SCHEMA_VERSION as SCHEMA_VERSION,
    GrainEntry as GrainEntry,
    GrainRequest as GrainRequest,
    Library as Library,
    LibraryDocument as LibraryDocument,
    PigmentEntry as PigmentEntry,
    library_json_schema as library_json_schema,
    load as load,
    schema as schema,
    validate as validate,
)
