# pre-commit install  (pre-commit itself: pip install pre-commit; the tools come from the dev extra,
# pip install -e ".[dev]"; nothing is fetched)
repos:
  - repo: local
    hooks:
      - id: ruff-check
        name: ruff check
        entry: ruff check
        language: system
        types: [python]
      - id: ruff-format
        name: ruff format --check
        entry: ruff format --check
        language: system
        types: [python]
      - id: mypy
        name: mypy
        entry: mypy  # the packages listed in [tool.mypy] files, not the staged files one by one
        language: system
        types: [python]
        pass_filenames: false
