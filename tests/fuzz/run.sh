#!/usr/bin/env bash
# Runs every libFuzzer target on a copy of its seed corpus and prints each one's execution
# count. Usage: tests/fuzz/run.sh [SECONDS_PER_TARGET] [RUNS_PER_TARGET]
# (defaults 60 s, no run limit; either ends a target). Needs `cmake --preset fuzz &&
# cmake --build --preset fuzz`; HIMM_FUZZ_BUILD names another build directory (the asan
# preset's build-asan builds the fuzzers too).
# Exit code: 0 when no target found a crash, 1 otherwise (the reproducer is kept and named).
set -euo pipefail
cd "$(dirname "$0")/../.."
build=${HIMM_FUZZ_BUILD:-build-fuzz}
seconds=${1:-60}
runs=${2:--1}
targets=(fuzz_requests fuzz_images fuzz_episode_json fuzz_config fuzz_model_replies
         fuzz_ros_messages fuzz_bags fuzz_mcap)
failed=0
for t in "${targets[@]}"; do
  work=$(mktemp -d)
  cp -r "tests/fuzz/corpus/$t/." "$work/"
  log="$work.log"
  if "$build/tests/fuzz/$t" -max_total_time="$seconds" -runs="$runs" -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$work.crash-" "$work" >"$log" 2>&1; then
    status=ok
  else
    status=CRASH
    failed=1
  fi
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$log" | grep -o '[0-9]*$' || echo 0)
  printf '%-20s %-6s executions %s (%s s)\n' "$t" "$status" "$execs" "$seconds"
  if [ "$status" != ok ]; then
    tail -40 "$log" >&2
    ls "$work".crash-* >&2 2>/dev/null || true
  else
    rm -rf "$work" "$log"
  fi
done
exit "$failed"
