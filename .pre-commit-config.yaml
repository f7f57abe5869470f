# ruff on every commit; `make test` runs the same check (and the rest) in CI
repos:
  - repo: https://github.com/astral-sh/ruff-pre-commit
    rev: v0.17.7
    hooks:
      - id: ruff
        args: [--fix]
        files: ^(pipeline|tests|bench)/
