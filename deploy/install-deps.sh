#!/usr/bin/env bash
# Installs every Debian 12 package that himm's build, tests and tools need.
# Idempotent: packages already present are left alone. Must run as root.
set -euo pipefail

packages=(
  build-essential cmake ninja-build ccache pkg-config git
  clang-format clang-tidy clang-14 libclang-rt-14-dev
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools
  cyclonedds-dev cyclonedds-tools
  libeigen3-dev libopencv-dev libdeflate-dev liblz4-dev libzstd-dev
  libsqlite3-dev sqlite3
  libprotobuf-dev protobuf-compiler
  libcurl4-openssl-dev
  libgtest-dev libgmock-dev googletest libbenchmark-dev
  libcli11-dev nlohmann-json3-dev libyaml-cpp-dev libspdlog-dev libfmt-dev
  libhnswlib-dev libcpp-httplib-dev libssl-dev openssl
  libfaiss-dev  # himm-bench-index only: FAISS HNSW beside himm's
  iproute2 nftables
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

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps.sh: all ${#packages[@]} packages already installed"
  exit 0
fi

echo "install-deps.sh: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends "${missing[@]}"
# The downloaded .deb files are not needed once installed (hundreds of MB beside a build).
apt-get clean
