"""Regenerate the JSON Schemas shipped in naraehon_fit/data (fit.json and the parameter library) from the typed
models: run after changing naraehon_fit/outputs/fitfile.py or naraehon_fit/outputs/library/model.py.

    .venv/bin/python tools/write_schemas.py
"""

from naraehon_fit.outputs.schemas import write_schemas

if __name__ == "__main__":
    for path in write_schemas():
        print(path)
