# pre-commit (https://pre-commit.com): `pre-commit install` once, then every commit is checked
# with the workspace's own pinned ruff (requirements/python.txt) and the ruff.toml that
# tests/test_lint.py checks in CI. A local hook: it needs no download beyond the venv.
default_install_hook_types: [pre-commit, commit-msg]
repos:
  - repo: local
    hooks:
      - id: ruff
        name: ruff (ruff.toml)
        entry: .venv/bin/ruff check --force-exclude
        language: system
        types: [python]
      - id: commit-subject
        name: commit subject under 72 characters
        entry: scripts/check_commit_subject.sh
        language: script
        stages: [commit-msg]
