# Two commands on a fresh machine: `make demo` and `make test`.
PYTHON ?= python3.11
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test test-all lint typecheck docs check bench stress notebooks clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found; set PYTHON=/path/to/python3.11" >&2; exit 2; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,notebooks,dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/fit-pigment --config configs/gunjo.yaml --no-posterior

# `make test` runs every test not marked `slow` (the CI gate); `make test-all`
# adds the slow ones (long fits, posterior chains, full-geometry gradients).
test: $(STAMP)
	$(PY) -m pytest -n 2 -q -m "not slow"

test-all: $(STAMP)
	$(PY) -m pytest -n 2 -q

# The gate that .ci/run passes before the tests (and .pre-commit-config.yaml runs on commit): ruff's default
# rules and its formatter, pyright (basic on the package, strict on naraehon_fit/physics), the documentation
# built with warnings as errors (into site/).
# ruff checks every Python file git does not ignore (the generated notebooks are excluded in pyproject.toml).
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

typecheck: $(STAMP)
	$(VENV)/bin/pyright

docs: $(STAMP)
	$(VENV)/bin/mkdocs build --strict --site-dir site

check: lint typecheck docs

bench: $(STAMP)
	$(PY) -m benchmarks.run $(BENCH_ARGS)

stress: $(STAMP)
	$(PY) -m benchmarks.run --only stress $(BENCH_ARGS)
	NARAEHON_FUZZ_EXAMPLES=20000 $(PY) -m pytest -n 2 -q -p no:cacheprovider tests/test_fuzz_config.py tests/spectra/test_fuzz_readers.py tests/outputs/test_fuzz_scene.py
	NARAEHON_FUZZ_EXAMPLES=20000 $(PY) -m pytest -n 2 -q -p no:cacheprovider tests/spectra/test_fuzz_oceanview.py tests/posterior/test_fuzz_chain.py tests/cli/test_fuzz_cli.py
	$(PY) -m benchmarks.reliability --trials 20

# Opens the analysis notebooks in JupyterLab (from the venv); NB_ARGS e.g. '--no-browser --port 8899'.
notebooks: $(STAMP)
	$(VENV)/bin/jupyter lab --notebook-dir=notebooks $(NB_ARGS)

clean:
	rm -rf $(VENV) out site .pytest_cache
