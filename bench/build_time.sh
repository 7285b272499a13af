#!/usr/bin/env bash
# Build time and generated-code size against the element count: a tether of
# N elements is generated (`tros emit`) and compiled as its own crate in
# release mode; codegen time and rustc time are reported separately.
# Usage: bench/build_time.sh [N ...]   (default: 10 10000)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
counts=("${@:-10 10000}")
[ $# -eq 0 ] && counts=(10 10000)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cargo build --release -q --manifest-path "$root/Cargo.toml" -p tros
tros="$root/target/release/tros"

spec() { # N
  cat <<TOML
[model]
name = "tether-$1"
dimensions = 3
[gravity]
uniform = [0.0, 0.0, -9.81]
[[anchor]]
name = "top"
position = [0.0, 0.0, 0.0]
[[node]]
name = "payload"
mass = 10.0
position = [1000.0, 0.0, 0.0]
[[tether]]
name = "line"
from = "top"
to = "payload"
elements = $1
rest_length = 1000.0
young_modulus = 1.0e11
area = 1.0e-5
density = 7800.0
law = "tension-only"
[solver]
t_end = 0.001
TOML
}

mkdir -p "$work/crate/src"
cat > "$work/crate/Cargo.toml" <<TOML
[package]
name = "build-time-probe"
version = "0.0.0"
edition = "2021"
[dependencies]
tros-runtime = { path = "$root/runtime" }
[workspace]
TOML
echo 'include!("model.rs");' > "$work/crate/src/lib.rs"
# Warm the dependencies once.
spec 10 > "$work/warm.toml"; "$tros" emit "$work/warm.toml" > "$work/crate/src/model.rs"
CARGO_TARGET_DIR="$work/target" cargo build --release -q --manifest-path "$work/crate/Cargo.toml"

printf '%-10s %-12s %-12s %-12s %-10s\n' elements codegen_s rustc_s bytes lines
for n in "${counts[@]}"; do
  spec "$n" > "$work/s$n.toml"
  t0=$(date +%s.%N)
  "$tros" emit "$work/s$n.toml" > "$work/crate/src/model.rs"
  t1=$(date +%s.%N)
  CARGO_TARGET_DIR="$work/target" cargo build --release -q --manifest-path "$work/crate/Cargo.toml"
  t2=$(date +%s.%N)
  printf '%-10s %-12.3f %-12.3f %-12s %-10s\n' "$n" "$(awk "BEGIN{print $t1 - $t0}")" "$(awk "BEGIN{print $t2 - $t1}")" \
    "$(wc -c < "$work/crate/src/model.rs")" "$(wc -l < "$work/crate/src/model.rs")"
done
