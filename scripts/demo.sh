#!/usr/bin/env bash
# Set up the workspace (idempotent) and run the main job in simulation: the node graph
# plans, follows and records a path on the PyBullet UR10e. Extra arguments go to the demo
# (see --help); results land in out/demo/summary.json.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cd "$root"
exec "$root/ros2_ws/install/sim_bridge/lib/sim_bridge/demo" "$@"
