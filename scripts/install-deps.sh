#!/usr/bin/env bash
# Installs the Debian 12 packages patrold builds and tests with, and only those that are
# missing: idempotent, and a no-op (no apt call at all) when everything is present.
set -euo pipefail

packages=(
  build-essential cmake pkg-config ccache
  libeigen3-dev libopencv-dev libboost-dev libboost-program-options-dev
  libsqlite3-dev libsqlitecpp-dev libspdlog-dev libserial-dev nlohmann-json3-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libssl-dev libyaml-cpp-dev libsystemd-dev
  clang libclang-rt-14-dev  # the libFuzzer targets (tests/fuzz) build with clang
)
# Node.js and npm: the build stages the dashboard with three.js from the npm registry
# (web_static/package-lock.json). Debian's, unless a node with npm is already there (a
# machine may carry a newer Node.js from elsewhere, which Debian's npm would conflict with).
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  packages+=(nodejs npm)
fi
# Extra groups: scripts ask for them by name (e.g. `install-deps.sh browser`).
for group in "$@"; do
  case "$group" in
    pcl) packages+=(libpcl-dev) ;;
    demo) packages+=(curl jq) ;;  # scripts/run-demo.sh drives the API with them
    browser) packages+=(chromium) ;;  # the browser tests (tests/browser) drive it headless
    *) echo "install-deps.sh: unknown group '$group' (known: pcl, demo, browser)" >&2; exit 2 ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null || true)
  [ "$status" = installed ] || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0

echo "install-deps.sh: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO=sudo
export DEBIAN_FRONTEND=noninteractive
# A package list that is older than a day (or absent) may not know the packages.
if [ -z "$(find /var/lib/apt/lists -maxdepth 1 -name '*Packages*' -mmin -1440 2>/dev/null | head -1)" ]; then
  $SUDO apt-get update -q
fi
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
