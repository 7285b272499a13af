#!/usr/bin/env bash
# Part 3(d): build time and generated-code size against the element count,
# by bench/build_time.sh (a 3-D tension-only tether emitted with `tros emit`
# and compiled as its own crate, release, warm dependencies), at 10 … 100,000
# elements; its table is kept as bench/results/rust-build-time.csv.
# (The codegen time and size of this crate's own 2-D specs are in
# bench/results/rust-scaling-ops.csv, from `cargo run --release --bin scaling`.)
# Usage: bench/rust-peers/build_time.sh [N ...]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
counts=("$@")
[ $# -eq 0 ] && counts=(10 100 1000 10000 100000)
out=$(bash "$root/bench/build_time.sh" "${counts[@]}")
echo "$out"
{
  echo "elements,codegen_s,rustc_s,generated_bytes,generated_lines"
  echo "$out" | awk 'NR > 1 && $1 ~ /^[0-9]+$/ { print $1 "," $2 "," $3 "," $4 "," $5 }'
} > "$root/bench/results/rust-build-time.csv"
echo "wrote $root/bench/results/rust-build-time.csv"
