#!/usr/bin/env bash
# Set up the workspace: create .venv/ at the repository root, install the pinned
# dependencies and colcon-build ros2_ws/. Idempotent: each step runs only when its inputs
# changed since the last run, so a second call returns in about a second.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

python="${PYTHON:-python3}"
venv="$root/.venv"

if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating $venv with $("$python" --version)"
  "$python" -m venv "$venv"
fi

requirements_hash=$(cat requirements/*.txt | sha256sum | cut -d' ' -f1)
if [ "$(cat "$venv/.requirements.sha256" 2>/dev/null || true)" != "$requirements_hash" ]; then
  echo "[setup] installing pinned dependencies (requirements/*.txt)"
  "$venv/bin/pip" install --quiet -r requirements/ros-wheels.txt -r requirements/python.txt
  echo "$requirements_hash" > "$venv/.requirements.sha256"
else
  echo "[setup] dependencies up to date"
fi

# The build is redone when any file under ros2_ws/src changed (content hash), so the
# install tree never lags the sources.
source_files=$(cd ros2_ws && find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' \
  | LC_ALL=C sort)
source_hash=$(cd ros2_ws && printf '%s\n' "$source_files" | tr '\n' '\0' | xargs -0 sha256sum \
  | sha256sum | cut -d' ' -f1)
if [ "$(cat ros2_ws/install/.source.sha256 2>/dev/null || true)" != "$source_hash" ]; then
  # colcon never removes what a package no longer installs: after a source file was removed
  # or renamed (a module, and the console script named after it) the build starts from
  # scratch, so the old name does not stay importable and runnable. Otherwise it is
  # incremental, and a running node's files are replaced, never missing.
  if [ -f ros2_ws/install/.source.files ] && [ -n "$(LC_ALL=C comm -23 \
      ros2_ws/install/.source.files <(printf '%s\n' "$source_files"))" ]; then
    echo "[setup] a source file was removed or renamed: building ros2_ws from scratch"
    rm -rf ros2_ws/build ros2_ws/install
  fi
  echo "[setup] colcon build (ros2_ws)"
  # setuptools' deprecation notices for `setup.py install` are noise here: colcon drives it.
  (cd ros2_ws && PATH="$venv/bin:$PATH" PYTHONWARNINGS=ignore "$venv/bin/colcon" build \
    --event-handlers console_cohesion- summary+)
  test -f ros2_ws/install/setup.bash || { echo "[setup] colcon build failed" >&2; exit 1; }
  echo "$source_hash" > ros2_ws/install/.source.sha256
  printf '%s\n' "$source_files" > ros2_ws/install/.source.files
else
  echo "[setup] workspace build up to date"
fi
echo "[setup] done: source scripts/env.sh to use the workspace"
