#!/usr/bin/env bash
# Set up the workspace (idempotent) and run the main job: the end-to-end experiment in
# simulation on its default (full) configuration. Extra arguments go to `experiment`
# (--mode quick, --output-dir, --fresh; see --help). Results: out/experiment/summary.json
# and report.html. Rerunning resumes an unfinished run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cd "$root"
exec "$root/ros2_ws/install/belt_experiment/lib/belt_experiment/experiment" "$@"
