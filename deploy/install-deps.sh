#!/usr/bin/env bash
# Installs every Debian 12 package that himm's build, tests and tools need, and the npm
# packages of the tests' independent MCAP readers (tests/interop/mcap, from its lock file).
# Idempotent: packages already present are left alone. Must run as root.
set -euo pipefail

packages=(
  build-essential cmake ninja-build ccache pkg-config git
  clang-format clang-tidy clang-14 libclang-rt-14-dev
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools
  cyclonedds-dev cyclonedds-tools
  libeigen3-dev libopencv-dev libdeflate-dev liblz4-dev libzstd-dev
  libsqlite3-dev sqlite3
  libpq-dev postgresql-15  # store.backend postgresql; the tests start their own servers
  libprotobuf-dev protobuf-compiler
  libcurl4-openssl-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libyaml-cpp-dev libspdlog-dev libfmt-dev
  libhnswlib-dev libcpp-httplib-dev libssl-dev openssl
  libfaiss-dev  # himm-bench-index only: FAISS HNSW beside himm's
  iproute2 nftables
  nodejs  # the tests' MCAP readers (tests/interop/mcap); npm comes with it or below
  libsystemd-dev systemd
  adduser file dpkg-dev util-linux
)

if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps.sh: run as root (apt-get needs it)" >&2
  exit 1
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

# Debian's nodejs comes without npm; NodeSource's carries its own (and conflicts with
# Debian's npm), so npm is asked for only when there is none.
command -v npm >/dev/null 2>&1 || missing+=(npm)

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps.sh: all ${#packages[@]} packages already installed"
else
  echo "install-deps.sh: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -q
  apt-get install -y -q --no-install-recommends "${missing[@]}"
  # The downloaded .deb files are not needed once installed (hundreds of MB beside a build).
  apt-get clean
fi

# The npm packages, as the lock file pins them, unless that lock is installed already.
interop="$(cd "$(dirname "$0")/.." && pwd)/tests/interop/mcap"
if ! cmp -s "$interop/package-lock.json" "$interop/node_modules/.himm-installed-lock"; then
  echo "install-deps.sh: installing the npm packages of tests/interop/mcap"
  npm ci --prefix "$interop" --no-audit --no-fund --ignore-scripts --loglevel=error
  cp "$interop/package-lock.json" "$interop/node_modules/.himm-installed-lock"
fi
