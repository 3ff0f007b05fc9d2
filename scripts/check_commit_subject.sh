#!/usr/bin/env bash
# commit-msg hook (.pre-commit-config.yaml): the subject is one line under 72 characters,
# separated from the body by a blank line (CONTRIBUTING.md, "Commits").
set -euo pipefail
subject=$(head -n 1 "$1")
if [ "${#subject}" -ge 72 ]; then
  echo "commit subject is ${#subject} characters; keep it under 72, details in the body" >&2
  exit 1
fi
if [ "$(sed -n 2p "$1")" != "" ]; then
  echo "leave a blank line between the subject and the body" >&2
  exit 1
fi
