# The checks of .ci/run that take seconds, as git hooks: `pre-commit install` once
# (pip install -e '.[test]' brings pre-commit, ruff and mypy). They run the tools of your
# environment, so the hooks and CI use the same versions.
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check fpfm_cli tests bench tools
        language: system
        types: [python]
        pass_filenames: false
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check fpfm_cli tests bench tools
        language: system
        types: [python]
        pass_filenames: false
      - id: mypy
        name: mypy (fpfm_cli, pydantic plugin)
        entry: mypy
        language: system
        types: [python]
        pass_filenames: false
      - id: import-layers
        name: import layers (tests/test_layers.py)
        entry: python -m pytest -q tests/test_layers.py
        language: system
        types: [python]
        pass_filenames: false
