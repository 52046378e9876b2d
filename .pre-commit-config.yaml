# The same gate as `make lint typecheck` and .ci/run, on commit: `pre-commit install` once (pre-commit is not a
# dependency of the package: `pip install pre-commit`). The hooks run the tools pinned in the `dev` extra from the
# project's venv (`make test` or `pip install -e '.[dev]'` installs them), so that a commit and CI agree.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types_or: [python, pyi]
      - id: ruff-format
        name: ruff format --check
        entry: .venv/bin/ruff format --check --force-exclude
        language: system
        types_or: [python, pyi, markdown]  # ruff also formats the Python code blocks of Markdown files
      - id: pyright
        name: pyright
        entry: .venv/bin/pyright
        language: system
        types_or: [python, pyi]
        pass_filenames: false
