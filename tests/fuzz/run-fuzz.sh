#!/usr/bin/env bash
# Builds the libFuzzer targets with clang++ (AddressSanitizer + UBSan) and runs each for
# a bounded time from the seed corpus. Exits non-zero on a build failure or a finding.
# Usage: run-fuzz.sh BUILD_DIR [SECONDS_PER_TARGET]   (default 20 s)
# The main build uses g++; this script is the only place clang++ is needed.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
src=$(cd "$here/../.." && pwd)
out=${1:?usage: run-fuzz.sh BUILD_DIR [SECONDS]}
seconds=${2:-20}
cxx=${CLANGXX:-$(command -v clang++-14 || command -v clang++)}
mkdir -p "$out"

flags=(-std=c++20 -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
       -fno-omit-frame-pointer -I"$src")
declare -A sources=(
  [lms200_telegram]="$src/hardware/sick/lms200_telegram.cpp $src/hardware/sick/lms200_reply.cpp $src/hardware/sick/lms200_interlace.cpp"
  [ptu_reply]="$src/hardware/ptu/ptu_protocol.cpp"
  [powercube_frame]="$src/hardware/powercube/powercube_protocol.cpp"
  [api_request]="$src/api/target.cpp $src/api/json_input.cpp $src/api/problem.cpp"
)
status=0
for target in lms200_telegram ptu_reply powercube_frame api_request; do
  bin="$out/${target}_fuzz"
  # shellcheck disable=SC2086 # the source list is split on purpose
  "$cxx" "${flags[@]}" "$here/${target}_fuzz.cpp" ${sources[$target]} -o "$bin"
  # New inputs go to a scratch corpus; the seeds in the repository stay as they are.
  work="$out/${target}_corpus"
  mkdir -p "$work"
  echo "run-fuzz.sh: $target for ${seconds}s"
  if ! (cd "$out" && "$bin" -max_total_time="$seconds" -max_len=4096 -timeout=10 \
          -print_final_stats=1 "$work" "$here/corpus/$target"); then
    echo "run-fuzz.sh: $target FAILED (crash input in $out)" >&2
    status=1
  fi
done
exit $status
