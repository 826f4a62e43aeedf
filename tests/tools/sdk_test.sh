#!/usr/bin/env bash
# The SDK as a robot team uses it: himm installed into an empty prefix, the out-of-tree
# example (examples/robot_client) built against that prefix alone — with find_package(himm)
# on the shared and on the static library, and with pkg-config — and each build run against
# the installed himmd.
#
#   sdk_test.sh BUILD_DIR SOURCE_DIR HIMM_MAKE_EPISODE
set -euo pipefail
build="$1" source="$2" make_episode="$3"
work="$(mktemp -d /tmp/himm-sdk-XXXXXX)"
himmd_pid=""
cleanup() {
  [ -z "$himmd_pid" ] || kill "$himmd_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
fail() { echo "sdk_test: $*" >&2; [ ! -f "$work/himmd.log" ] || tail -20 "$work/himmd.log" >&2; exit 1; }

prefix="$work/prefix"
cmake --install "$build" --prefix "$prefix" > "$work/install.log" || fail "cmake --install failed"
for f in bin/himmd bin/himmctl bin/himm-sim bin/himm-keystore include/himm/client/client.h \
         include/himm/wire/dds_options.h lib/libhimm_client.so lib/libhimm_client.a \
         lib/libhimm_agent.so lib/cmake/himm/himmConfig.cmake \
         lib/cmake/himm/himmConfigVersion.cmake lib/pkgconfig/himm-client.pc \
         lib/systemd/system/himmd.service share/himm/himmd.example.yaml \
         share/himm/fastdds-profiles.xml share/himm/prompts/verify_place.v1.txt \
         share/himm/ros/himm_msgs/package.xml share/himm/security/roles.txt; do
  [ -e "$prefix/$f" ] || fail "not installed: $f"
done
[ ! -e "$prefix/include/himm/wire/dds.h" ] || fail "Fast DDS's side of the edge was installed"
for f in common/child_process.h common/durable_file.h common/health.h common/metrics.h \
         common/validation.h common/image_codec.h; do
  [ ! -e "$prefix/include/himm/$f" ] || fail "an internal header was installed: $f"
done
# The example is built from a copy: nothing of the source or build tree is on its paths.
cp -r "$source/examples/robot_client" "$work/src"

"$make_episode" "$work/episode" --steps 6 --episode-id sdk-ep --robot sdk-robot > /dev/null
domain=$((100 + $$ % 100))
partition="himm-sdk-$$"
"$prefix/bin/himmd" --db "$work/himm.db" --domain "$domain" --partition "$partition" \
  --set "dds.interfaces=[127.0.0.1]" --set "dds.initial_peers=[127.0.0.1]" \
  > "$work/himmd.log" 2>&1 &
himmd_pid=$!
args=(--domain "$domain" --partition "$partition" --peer 127.0.0.1 --interface 127.0.0.1)

run_example() {  # NAME BINARY
  local out="$work/$1.out"
  "$2" "$work/episode" "${args[@]}" --steps 4 > "$out" 2> "$work/$1.err" ||
    fail "$1 failed: $(cat "$work/$1.err")"
  grep -q "^ended sdk-ep" "$out" || fail "$1 did not finish its session: $(cat "$out")"
  grep -q "^ingested step" "$out" || fail "$1 ingested nothing"
  echo "sdk_test: $1 ok"
}

for variant in shared static; do
  static=OFF
  [ "$variant" = static ] && static=ON
  cmake -S "$work/src" -B "$work/build-$variant" -G Ninja -DCMAKE_PREFIX_PATH="$prefix" \
    -DROBOT_CLIENT_STATIC=$static > "$work/configure-$variant.log" 2>&1 ||
    fail "configure ($variant): $(tail -20 "$work/configure-$variant.log")"
  cmake --build "$work/build-$variant" > "$work/build-$variant.log" 2>&1 ||
    fail "build ($variant): $(tail -30 "$work/build-$variant.log")"
  run_example "find_package-$variant" "$work/build-$variant/robot_client"
done
# Shared: the program loads the installed library, with its SOVERSION.
# (ldd's output is taken whole first: `ldd | grep -q` under pipefail fails when grep stops
# reading early and ldd dies of SIGPIPE, as it does with a long dependency list.)
shared_libs=$(ldd "$work/build-shared/robot_client")
grep -q "libhimm_client.so.0.1 => $prefix/lib/" <<< "$shared_libs" ||
  fail "the shared build does not load the prefix's libhimm_client.so.0.1: $shared_libs"
static_libs=$(ldd "$work/build-static/robot_client")
! grep -q libhimm_client <<< "$static_libs" || fail "the static build loads libhimm_client.so"

export PKG_CONFIG_PATH="$prefix/lib/pkgconfig"
flags="$(pkg-config --cflags --libs himm-client)" || fail "pkg-config himm-client"
# shellcheck disable=SC2086
c++ -std=c++20 "$work/src/robot_client.cc" -o "$work/robot_client-pc" $flags \
  -Wl,-rpath,"$prefix/lib" 2> "$work/pc.log" || fail "pkg-config build: $(tail -20 "$work/pc.log")"
run_example pkg-config "$work/robot_client-pc"
