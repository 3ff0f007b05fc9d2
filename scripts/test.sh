#!/usr/bin/env bash
# Set up the workspace (idempotent) and run the whole test suite: the packages' unit tests
# and the multi-process graph tests in tests/. Extra arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cd "$root"
exec python -m pytest ros2_ws/src/*/test tests "$@"
