# Environment of the RSC workspace. Sourced by ./rsc, the Makefile and tests; users never
# need to source it themselves. Expects RSC_ROOT to be the repository root.
: "${RSC_ROOT:?RSC_ROOT must point at the repository root}"
RSC_VENV="${RSC_VENV:-$RSC_ROOT/.venv}"
RSC_INSTALL="$RSC_ROOT/install"
export RSC_ROOT RSC_VENV RSC_INSTALL
export VIRTUAL_ENV="$RSC_VENV"
export PATH="$RSC_VENV/bin:$PATH"
# The ROS wheels install share/, lib/ and include/ into the venv prefix; colcon installs
# the workspace into install/ (merged). Both are ament prefixes.
export AMENT_PREFIX_PATH="$RSC_INSTALL:$RSC_VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$RSC_INSTALL:$RSC_VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
# colcon installs the ament_python packages into install/lib/pythonX.Y/site-packages of
# the venv's Python: X.Y is the one lib/python3.* directory of the venv (a glob, no
# interpreter start: this file is sourced by every ./rsc call).
_pylib=python3
for _d in "$RSC_VENV"/lib/python3.*; do [ -d "$_d" ] && _pylib="${_d##*/}"; done
export PYTHONPATH="$RSC_INSTALL/lib/$_pylib/site-packages${PYTHONPATH:+:$PYTHONPATH}"
unset _pylib _d
# --symlink-install puts the ament_python packages in develop mode: their modules and
# egg-info (entry points) stay in build/<pkg>, which colcon's setup.bash would add
# through each package's pythonpath_develop hook. Do the same here.
for _egg in "$RSC_ROOT"/build/rsc_*/*.egg-info; do
  [ -d "$_egg" ] && PYTHONPATH="$(dirname "$_egg"):$PYTHONPATH"
done
unset _egg
export PYTHONPATH
export LD_LIBRARY_PATH="$RSC_INSTALL/lib:$RSC_VENV/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# One thread per numerical library: the nodes share 2 cores with the simulator.
export OMP_NUM_THREADS="${OMP_NUM_THREADS:-1}"
export MKL_NUM_THREADS="${MKL_NUM_THREADS:-1}"
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
export PYTHONDONTWRITEBYTECODE=1
