#!/usr/bin/env bash
# The campaign layer's overhead per item (README, "Campaign overhead per
# item"): N small fit items run as one `coordinator campaign run` against
# the same N fits run bare (`coordinator fit`, one after the other),
# interleaved over ROUNDS rounds (bare, campaign, bare, campaign, ...) so
# that a change in the machine's load hits both alike.
#
#   scripts/campaign-overhead.sh COORDINATOR [N] [ROUNDS] [W] [SUBJECTS]
#
# N (default 4) copies of the first SUBJECTS (default: all 15) subjects of
# bump40 (`datasets generate`, the `datasets` binary next to COORDINATOR;
# trial files hard-linked), model bump-2dof, fit options `levels 1, points
# 3, polish-iters 0, widen-rounds 0`, W workers (default 2). Prints one line
# a round: bare s, campaign s, overhead s per item, and the campaign's time
# outside its items' clocks per item (wall minus the journal's `seconds` of
# the done items: start-up, dataset hashes, report and journal writes,
# summary); then the medians over the rounds.
set -euo pipefail

if [[ $# -lt 1 || $# -gt 5 ]]; then
    echo "usage: $0 COORDINATOR [N] [ROUNDS] [W] [SUBJECTS]" >&2
    exit 2
fi
bin="$(realpath "$1")"
n="${2:-4}"
rounds="${3:-3}"
workers="${4:-2}"
subjects="${5:-15}"
for v in "$n" "$rounds" "$workers" "$subjects"; do
    if ! [[ "$v" =~ ^[1-9][0-9]*$ ]]; then
        echo "$0: N, ROUNDS, W and SUBJECTS must be positive integers, got '$v'" >&2
        exit 2
    fi
done
gen="$(dirname "$bin")/datasets"
if [[ ! -x "$gen" ]]; then
    echo "$0: $gen not found (build it: cargo build --release -p datasets)" >&2
    exit 1
fi
tmp="$(mktemp -d)"
trap 'rm -rf -- "$tmp"' EXIT

"$gen" generate bump40 --subjects "$subjects" --seed 1 --out "$tmp/src" \
    --key "$tmp/src.key.json" >/dev/null
for i in $(seq 1 "$n"); do
    cp -rl "$tmp/src" "$tmp/pop-$i"
done
fit=(--model bump-2dof --levels 1 --points 3 --polish-iters 0 --widen-rounds 0)
cat >"$tmp/plan.toml" <<EOF
datasets = ["pop-*"]
models = ["bump-2dof"]
[analysis.fit]
levels = 1
points = 3
polish-iters = 0
widen-rounds = 0
EOF

now() { date +%s.%N; }
bare=()
camp=()
outside=()
over=()
for r in $(seq 1 "$rounds"); do
    t0="$(now)"
    for i in $(seq 1 "$n"); do
        "$bin" fit --dataset "$tmp/pop-$i" "${fit[@]}" --workers "$workers" \
            --out "$tmp/bare-$i.json" --force >/dev/null 2>&1
    done
    t1="$(now)"
    rm -rf -- "$tmp/campaign"
    "$bin" campaign run "$tmp/plan.toml" --dir "$tmp/campaign" --workers "$workers" \
        >/dev/null 2>"$tmp/campaign.stderr" || {
        cat "$tmp/campaign.stderr" >&2
        exit 1
    }
    t2="$(now)"
    b="$(echo "$t1 - $t0" | bc -l)"
    c="$(echo "$t2 - $t1" | bc -l)"
    bare+=("$b")
    camp+=("$c")
    # Journal lines are `CHECKSUM JSON`; a done item's `seconds` is its process's time.
    # The journal's segments: journal.log, journal.seg-000001.log, …
    items="$(python3 -c '
import glob, json, sys
print(sum(e["seconds"] for f in glob.glob(sys.argv[1] + "/journal*.log")
          for e in (json.loads(l.split(" ", 1)[1]) for l in open(f))
          if e["status"] == "done"))' "$tmp/campaign")"
    o="$(echo "($c - $items) / $n" | bc -l)"
    d="$(echo "($c - $b) / $n" | bc -l)"
    outside+=("$o")
    over+=("$d")
    printf 'round %d: %d items, bare %.2f s, campaign %.2f s, overhead %.3f s per item (outside the items: %.3f s)\n' \
        "$r" "$n" "$b" "$c" "$d" "$o"
done
median() { printf '%s\n' "$@" | sort -g | awk '{v[NR] = $1} END {print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}'; }
# The median of the rounds' own differences: a round pairs its bare and campaign runs.
printf 'median of %d rounds: bare %.2f s, campaign %.2f s, overhead %.3f s per item (outside the items: %.3f s; %d items, %d workers)\n' \
    "$rounds" "$(median "${bare[@]}")" "$(median "${camp[@]}")" "$(median "${over[@]}")" \
    "$(median "${outside[@]}")" "$n" "$workers"
