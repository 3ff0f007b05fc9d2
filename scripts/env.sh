# Source this file (bash) to use the workspace: the venv, the colcon install tree and the
# DDS settings every node of the project expects.
_belt_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
# shellcheck disable=SC1091
source "$_belt_root/.venv/bin/activate"
# colcon's setup scripts read unset variables; tolerate them whatever the caller's `set -u`.
case $- in *u*) _belt_nounset=1; set +u ;; *) _belt_nounset=0 ;; esac
# shellcheck disable=SC1091
source "$_belt_root/ros2_ws/install/setup.bash"
[ "$_belt_nounset" = 1 ] && set -u
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
# Keep discovery on this machine unless the user asks otherwise (a real UR10e needs SUBNET).
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export BELT_ROOT="$_belt_root"
unset _belt_root _belt_nounset
