# Hooks call the Makefile (hooks that fetch from remote repositories cannot install here).
repos:
  - repo: local
    hooks:
      - id: lint
        name: make lint
        entry: make lint
        language: system
        pass_filenames: false
