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
source_hash=$(cd ros2_ws && find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' -print0 \
  | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat ros2_ws/install/.source.sha256 2>/dev/null || true)" != "$source_hash" ]; then
  echo "[setup] colcon build (ros2_ws)"
  # From scratch (about 15 s): colcon never removes what a package no longer installs, so a
  # renamed module or console script would stay importable and runnable from the old tree.
  rm -rf ros2_ws/build ros2_ws/install
  # setuptools' deprecation notices for `setup.py install` are noise here: colcon drives it.
  (cd ros2_ws && PATH="$venv/bin:$PATH" PYTHONWARNINGS=ignore "$venv/bin/colcon" build \
    --event-handlers console_cohesion- summary+)
  test -f ros2_ws/install/setup.bash || { echo "[setup] colcon build failed" >&2; exit 1; }
  echo "$source_hash" > ros2_ws/install/.source.sha256
else
  echo "[setup] workspace build up to date"
fi
echo "[setup] done: source scripts/env.sh to use the workspace"
