#!/usr/bin/env bash
# Issue 12's speed figures in one run (README, "Continuous records" and
# "ARMAX"), for an idle machine: builds the release binaries, then
#   1. `coordinator fit` of Boileau & Rakheja to a generated road30 set
#      (9 × 64 s at 512 Hz, every option at its default, `--workers 2`),
#      timed with /usr/bin/time (target < 10 s wall);
#   2. the criterion bench `datasets/benches/road_fit.rs` on the same files
#      (one start, and the CLI's default starts, in process);
#   3. `benches/python/road_fit_scipy.py`, the same fit the scipy way (one
#      start from the published values, then the CLI's 8 starts: the same
#      job; target: biodyn >= 20x faster);
#   4. `coordinator armax` order search (480 candidates) on the 3 × 60 s at
#      62.5 Hz random-vibration set of tests/armax_continuous.rs, written by
#      `examples/armax_vibration_set.rs` (target < 5 s wall).
# Prints one summary line each (and the load average first: the figures
# mean something only on an idle machine).
#
#   scripts/speed-bench.sh [criterion measurement time, s (default 2)]
#
# Uses $CARGO_TARGET_DIR (default target/); needs python3 with numpy and scipy.
set -euo pipefail

cd "$(dirname "$0")/.."
measure="${1:-2}"
target="${CARGO_TARGET_DIR:-target}"
bin="$target/release"
tmp="$(mktemp -d)"
trap 'rm -rf -- "$tmp"' EXIT

cargo build --release -q -p coordinator -p worker -p publisher -p datasets
cargo build --release -q --example armax_vibration_set
export PATH="$bin:$PATH"

echo "load average before: $(cut -d' ' -f1-3 /proc/loadavg) ($(nproc) cores)"

"$bin/datasets" generate road30 --key "$tmp/road30.key.json" --out "$tmp/road30" >/dev/null
"$bin/examples/armax_vibration_set" "$tmp/vibration" >/dev/null

# 1. The road fit through the CLI.
/usr/bin/time -f "%e %U %S" -o "$tmp/fit.time" "$bin/coordinator" --dataset "$tmp/road30" \
    --model boileau-rakheja-4dof --workers 2 --out "$tmp/fit.json" >"$tmp/fit.out" 2>"$tmp/fit.err" \
    || { cat "$tmp/fit.err" >&2; exit 1; }
read -r wall user sys <"$tmp/fit.time"
sims="$(sed -n 's/^trial simulations: //p' "$tmp/fit.out")"
echo "road fit CLI (coordinator fit --model boileau-rakheja-4dof --workers 2, defaults):" \
    "$wall s wall, $user s user, $sys s sys, $sims trial simulations"

# 2. The criterion bench on the same files.
ROAD_FIT_DATASET="$tmp/road30" cargo bench -q -p datasets --bench road_fit -- \
    --warm-up-time 1 --measurement-time "$measure" >"$tmp/bench.out" 2>"$tmp/bench.err" \
    || { cat "$tmp/bench.err" >&2; exit 1; }
python3 - "$tmp/bench.out" >"$tmp/bench.lines" <<'EOF'
import re, sys

name = None
for line in open(sys.argv[1]):
    m = re.match(r"^(road_fit/\S+)", line)
    if m:
        name = m.group(1)
    t = re.search(r"time:\s+\[(\S+ \S+) (\S+ \S+) (\S+ \S+)\]", line)
    if t and name:
        print(f"{name} {t.group(2)} (range {t.group(1)} .. {t.group(3)})")
        name = None
EOF
while read -r line; do
    echo "road fit criterion bench: $line"
done <"$tmp/bench.lines"

# 3. The scipy way: one start, then the CLI's default 8 starts (the same
#    job as the CLI fit and the bench's default starts).
cli_wall="$wall"
for starts in 1 8; do
    /usr/bin/time -f "%e %U" -o "$tmp/scipy$starts.time" python3 benches/python/road_fit_scipy.py \
        "$tmp/road30" --starts "$starts" >"$tmp/scipy$starts.json" 2>"$tmp/scipy.err" \
        || { cat "$tmp/scipy.err" >&2; exit 1; }
    read -r swall suser <"$tmp/scipy$starts.time"
    python3 - "$tmp/scipy$starts.json" "$tmp/bench.lines" "$swall" "$suser" "$cli_wall" <<'EOF'
import json, re, sys

r = json.load(open(sys.argv[1]))
unit = {"s": 1.0, "ms": 1e-3, "µs": 1e-6, "us": 1e-6, "ns": 1e-9}
bench = {}
for line in open(sys.argv[2]):
    m = re.match(r"road_fit/\S+_(one_start|default_starts) (\S+) (\S+)", line)
    if m:
        bench[m.group(1)] = float(m.group(2)) * unit[m.group(3)]
case = "one_start" if r["starts"] == 1 else "default_starts"
ratio = ""
if case in bench:
    ratio = f", {r['wall_s'] / bench[case]:.1f}x the bench's {case} ({bench[case]:.2f} s)"
if r["starts"] != 1:
    ratio += f", {r['wall_s'] / float(sys.argv[5]):.1f}x the CLI fit's wall ({sys.argv[5]} s)"
print(f"road fit scipy ({r['starts']} start(s), {r['criterion']}): fit {r['wall_s']:.1f} s wall "
      f"({sys.argv[3]} s wall, {sys.argv[4]} s user with loading), cost {r['cost']:.6e}, "
      f"{r['evaluations']} evaluations of the best start{ratio}")
EOF
done

# 4. The ARMAX order search.
/usr/bin/time -f "%e %U %S" -o "$tmp/armax.time" "$bin/coordinator" armax --dataset "$tmp/vibration" \
    --orders na=1..6,nb=1..5,nc=0..3,nk=0..3 --criterion bic --lowpass-hz none --workers 2 \
    --out "$tmp/armax.json" >"$tmp/armax.out" 2>"$tmp/armax.err" \
    || { cat "$tmp/armax.err" >&2; exit 1; }
read -r wall user sys <"$tmp/armax.time"
echo "armax order search (480 candidates, 3 x 60 s at 62.5 Hz, --workers 2):" \
    "$wall s wall, $user s user, $sys s sys"
echo "load average after: $(cut -d' ' -f1-3 /proc/loadavg)"
