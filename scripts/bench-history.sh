#!/usr/bin/env bash
# Instruction counts of the main kernels over the project's history:
#
#   scripts/bench-history.sh [--commits N] [--out DIR]
#
# takes the last N (default 20) commits that touched src/sim/ or src/fit/,
# checks each out in a worktree of its own, builds this tree's tracked
# workloads (datasets/benches/tracked.rs with `--cfg tracked_history`: only
# the workloads whose library calls exist across the range, the lane kernel
# and the discretisation; benches/support/kernel.rs) against that commit's
# library, counts their instructions under callgrind as
# scripts/bench-baseline.sh does, and writes DIR/history.csv (all benches),
# DIR/<bench>.csv and DIR/<bench>.svg (instructions per unit of work,
# oldest commit left; the SVG is drawn by the tracked binary itself, no
# Python). Commits already in DIR/history.csv are skipped, so an
# interrupted run resumes; a commit whose library does not build the
# workloads is reported and skipped. One shared target directory
# (HISTORY_TARGET_DIR, default target/history) keeps the dependencies
# built once. Slow: a release build of the library per commit.
set -euo pipefail
cd "$(dirname "$0")/.."
root="$(pwd)"

n=20
out="docs/measurements/bench-history"
# Both options take a value.
while [ $# -ge 2 ] && [[ "$1" == --commits || "$1" == --out ]]; do
    [ "$1" = --commits ] && n="$2" || out="$2"
    shift 2
done
[ $# -eq 0 ] || { echo "usage: $0 [--commits N] [--out DIR]" >&2; exit 2; }
source scripts/lib/callgrind.sh
mkdir -p "$out"
csv="$out/history.csv"
[ -s "$csv" ] || echo "order,commit,bench,instructions_per_run,units_per_run,instructions_per_unit" >"$csv"

# This tree's binary draws the plots.
plotter="$(tracked_build)"
export CARGO_TARGET_DIR="${HISTORY_TARGET_DIR:-$root/target/history}"
export RUSTFLAGS="--cfg tracked_history"
work="$(mktemp -d)"
trap 'git worktree prune; rm -rf "$work"' EXIT

mapfile -t commits < <(git log --format=%H -n "$n" -- src/sim src/fit | tac)
order=0
for c in "${commits[@]}"; do
    order=$((order + 1))
    short="${c:0:12}"
    if grep -q ",$short," "$csv"; then
        echo "== $order/${#commits[@]} $short: in $csv already"
        continue
    fi
    echo "== $order/${#commits[@]} $short $(git log -1 --format=%s "$c" | cut -c1-70)"
    wt="$work/wt-$short"
    git worktree add --detach --quiet "$wt" "$c"
    # The current workload source, against this commit's library.
    mkdir -p "$wt/benches/support" "$wt/datasets/benches/tracked"
    cp benches/support/kernel.rs "$wt/benches/support/"
    cp datasets/benches/tracked.rs "$wt/datasets/benches/"
    cp datasets/benches/tracked/*.rs "$wt/datasets/benches/tracked/"
    grep -q '^name = "tracked"' "$wt/datasets/Cargo.toml" ||
        printf '\n[[bench]]\nname = "tracked"\nharness = false\n' >>"$wt/datasets/Cargo.toml"
    grep -q '^rayon' "$wt/datasets/Cargo.toml" ||
        sed -i 's/^\[dev-dependencies\]$/[dev-dependencies]\nrayon = "1.12"/' "$wt/datasets/Cargo.toml"
    if ! exe="$(cd "$wt" && tracked_build 2>"$work/build-$short.log")" || [ ! -x "$exe" ]; then
        echo "   does not build the tracked workloads (skipped):"
        grep -m 5 '^error' "$work/build-$short.log" | sed 's/^/   /' || true
        git worktree remove --force "$wt"
        continue
    fi
    # Another commit's build replaces the executable: keep this one's.
    cp "$exe" "$work/tracked-$short"
    "$work/tracked-$short" list >"$work/list"
    mkdir -p "$work/$short"
    callgrind_count_all "$work/tracked-$short" "$work/list" "$work/$short" |
        awk -F'\t' -v o="$order" -v c="$short" \
            '{printf "%d,%s,%s,%d,%s,%.4f\n", o, c, $1, $4 / $2, $3, $4 / $2 / $3}' >>"$csv"
    tail -n "$(wc -l <"$work/list")" "$csv" | sed 's/^/   /'
    git worktree remove --force "$wt"
done

# Orders are positions in this run's range: renumber the rows by it.
{
    head -n 1 "$csv"
    tail -n +2 "$csv" | while IFS=, read -r _ commit rest; do
        for i in "${!commits[@]}"; do
            [ "${commits[$i]:0:12}" = "$commit" ] && echo "$((i + 1)),$commit,$rest"
        done
    done | sort -t, -k1,1n -s
} >"$work/csv" && cp "$work/csv" "$csv"
for bench in $(tail -n +2 "$csv" | cut -d, -f3 | sort -u); do
    { head -n 1 "$csv"; grep ",$bench," "$csv"; } >"$out/$bench.csv"
done
"$plotter" plot "$csv" "$out"
