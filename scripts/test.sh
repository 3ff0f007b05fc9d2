#!/usr/bin/env bash
# Set up the workspace (idempotent) and run the whole test suite: the packages' unit tests
# and the multi-process graph tests in tests/. Extra arguments go to pytest.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/scripts/setup.sh"
# The experiment's report is checked as a person sees it, in headless Chromium (Debian's).
if ! command -v chromium >/dev/null 2>&1; then
  echo "[test] installing Debian's chromium (the report's rendering test)"
  if [ "$(id -u)" = 0 ]; then apt_get="apt-get"; else apt_get="sudo apt-get"; fi
  $apt_get update -qq && DEBIAN_FRONTEND=noninteractive $apt_get install -y -qq \
    --no-install-recommends chromium >/dev/null
fi
# shellcheck disable=SC1091
source "$root/scripts/env.sh"
cd "$root"
exec python -m pytest ros2_ws/src/*/test tests "$@"
