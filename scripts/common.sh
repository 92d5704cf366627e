# Sourced by the scripts: paths and the environment every command needs.
# Debian's ROS Python modules live in /usr/lib/python3/dist-packages; a pyenv python3 first on
# PATH hides them, so Debian's interpreter and tools go first.
CARVE_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd -P)"
CARVE_WS="${CARVE_WS:-$CARVE_ROOT/build/ws}"
CARVE_BUILD_TYPE="${CARVE_BUILD_TYPE:-Release}"
export PATH="/usr/bin:/bin:/usr/sbin:/sbin:$PATH"
export PYENV_VERSION=system
export DEBIAN_FRONTEND=noninteractive
# LibTorch's OpenMP threads busy-wait by default; on a shared or busy machine that makes a
# 2-thread forward many times slower than 1 thread. Passive waiting costs little when idle.
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"

carve_log() { echo "[carve] $*" >&2; }

# Sources the workspace's devel space (it sets ROS_PACKAGE_PATH, CMAKE_PREFIX_PATH, ...).
carve_source_ws() {
  if [ ! -f "$CARVE_WS/devel/setup.bash" ]; then
    carve_log "no workspace at $CARVE_WS: run scripts/setup first"
    return 1
  fi
  # setup.bash reads unset variables; relax nounset while sourcing it.
  set +u
  # shellcheck disable=SC1091
  source "$CARVE_WS/devel/setup.bash"
  set -u
  export ROS_PACKAGE_PATH="$CARVE_WS/src:${ROS_PACKAGE_PATH:-}"
}
