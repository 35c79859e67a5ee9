# Source this file (bash) after scripts/setup.sh: it puts the venv, the ROS libraries and the
# built packages on the environment, so `plant_node`, `controller_node` and the scripts run as
# plain commands.  `source scripts/env.sh`
_rb_root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
export VIRTUAL_ENV="$_rb_root/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
# colcon's setup.bash reads unset variables: source it with nounset off, then restore
case $- in *u*) _rb_nounset=1; set +u;; *) _rb_nounset=;; esac
# shellcheck disable=SC1091
source "$_rb_root/install/setup.bash"
[ -n "$_rb_nounset" ] && set -u
# The ROS wheels' shared libraries (what ros_wheels_bootstrapper would set by re-executing).
_rb_py=$("$VIRTUAL_ENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
_rb_ld="$VIRTUAL_ENV/lib"
for _rb_d in "$_rb_py"/ros_*.libs; do _rb_ld="$_rb_ld:$_rb_d"; done
export LD_LIBRARY_PATH="$_rb_ld${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
# What a sourced /opt/ros/jazzy/setup.bash sets (ros2 doctor and other tools read them).
export ROS_DISTRO=jazzy ROS_VERSION=2 ROS_PYTHON_VERSION=3
for _rb_d in roofbolter_ros roofbolter_plant roofbolter_control roofbolter_analysis roofbolter_study; do
  export PATH="$_rb_root/install/$_rb_d/lib/$_rb_d:$PATH"
done
unset _rb_root _rb_py _rb_ld _rb_d _rb_nounset
