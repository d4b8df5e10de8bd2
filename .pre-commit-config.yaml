# pre-commit hooks: `pip install pre-commit && pre-commit install` runs them on every commit.
# The same checks as `make lint` (which also runs the import contracts).
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.8  # the ruff of the test extra (make venv) when this was written
    hooks:
      - id: ruff-check
        files: ^(atlas|pipelines|tests|docs)/.*\.py$
      - id: ruff-format
        files: ^(atlas|pipelines|tests|docs)/.*\.py$
