#!/usr/bin/env bash
# Long runs: wall time of the bundled runs, this build against another one
# (interleaved, medians of N), and peak RSS against run length.
#   bench/streaming.sh OLD_TROS [N]
# OLD_TROS: a tros binary of the build to compare with (e.g. one built from
# the commit before the stepper). Writes into target/bench-streaming/.
# WALL_ONLY=1 skips the RSS table (its 10,000 s run takes minutes).
# The new build runs twice per round: with --no-peaks (the same work as the
# old binary) and as shipped (true peaks located on every step).
set -euo pipefail
cd "$(dirname "$0")/.."
old=$1; n=${2:-5}
cargo build --release -q -p tros
new=target/bench-streaming/tros-new
mkdir -p target/bench-streaming && cp target/release/tros "$new"
out=target/bench-streaming/out
wall() { # binary spec [flags]: wall seconds of one run
  local b=$1 s=$2; shift 2
  local t0=$(date +%s.%N)
  "$b" run "$s" --out "$out" --quiet --no-plots "$@" > /dev/null
  echo "$(date +%s.%N) - $t0" | bc
}
echo "## wall time, medians of $n interleaved runs (s)"
echo "| spec | old | new --no-peaks | new | (new --no-peaks)/old | new/old |"
echo "|---|---|---|---|---|---|"
median() { printf '%s\n' "$@" | sort -g | sed -n "$(( (n+1)/2 ))p"; }
for s in model-spec/models/*.toml; do
  os=(); ms=(); ns=()
  for i in $(seq "$n"); do
    os+=("$(wall "$old" "$s")"); ms+=("$(wall "$new" "$s" --no-peaks)"); ns+=("$(wall "$new" "$s")")
  done
  mo=$(median "${os[@]}"); mm=$(median "${ms[@]}"); mn=$(median "${ns[@]}")
  printf '| %s | %.3f | %.3f | %.3f | %.3f | %.3f |\n' "$(basename "$s" .toml)" "$mo" "$mm" "$mn" \
    "$(echo "$mm / $mo" | bc -l)" "$(echo "$mn / $mo" | bc -l)"
done
if [ -n "${WALL_ONLY:-}" ]; then exit 0; fi
echo
echo "## peak RSS against run length (falling-5kg, interval 0.01 s, plots on)"
echo "| t_end (s) | node rows | tables (MB) | new RSS (MB) | old RSS (MB) |"
echo "|---|---|---|---|---|"
for T in 12 120 1200 10000; do
  /usr/bin/time -f %M "$new" run model-spec/models/falling-5kg.toml --t-end "$T" --out "$out" --quiet --max-output 10GB > /dev/null 2> target/bench-streaming/rss
  rn=$(tail -1 target/bench-streaming/rss)
  mb=$(du -sm --exclude='*.png' --exclude='*.svg' "$out" | cut -f1)
  rows=$(( $(wc -l < "$out/nodes.csv") - 1 ))
  ro="-"
  if [ "$T" != 10000 ]; then
    /usr/bin/time -f %M "$old" run model-spec/models/falling-5kg.toml --t-end "$T" --out "$out" --quiet > /dev/null 2> target/bench-streaming/rss
    ro=$(( $(tail -1 target/bench-streaming/rss) / 1024 ))
  fi
  echo "| $T | $rows | $mb | $(( rn / 1024 )) | $ro |"
done
rm -rf "$out"
