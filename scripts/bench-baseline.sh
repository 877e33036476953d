#!/usr/bin/env bash
# The tracked workloads (datasets/benches/tracked.rs) against their baselines
# in benches/baselines/ (one JSON file per group).
#
#   scripts/bench-baseline.sh --check   compare this tree with the baselines:
#                                       exit 1 on an instruction-count rise
#                                       above 3 % (table of what moved); wall
#                                       times are printed as information; a
#                                       baseline of another CPU is skipped
#                                       ("no baseline for this CPU")
#   scripts/bench-baseline.sh --update  measure and rewrite the baselines (a
#                                       deliberate change: commit the files)
#
# Options: --no-wall (instruction counts only, no criterion run), --only
# SUBSTRING (the workloads whose name has it; --check then compares those).
# Instruction counts come from valgrind's callgrind, one process per
# workload, counting only the workload's runs (`tracked_region`; the setup
# runs uninstrumented). BENCH_JOBS (default 2) callgrind processes run at
# once: counts do not depend on the load. Needs valgrind; no Python.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/lib/callgrind.sh

mode=""
wall=1
only=""
while [ $# -gt 0 ]; do
    case "$1" in
        --check | --update) mode="$1" ;;
        --no-wall) wall=0 ;;
        --only) only="$2"; shift ;;
        *) echo "usage: $0 --check|--update [--no-wall] [--only SUBSTRING]" >&2; exit 2 ;;
    esac
    shift
done
[ -n "$mode" ] || { echo "usage: $0 --check|--update [--no-wall] [--only SUBSTRING]" >&2; exit 2; }
[ "$mode" = --check ] || [ -z "$only" ] || { echo "--update rewrites whole groups: no --only" >&2; exit 2; }
command -v valgrind >/dev/null || { echo "valgrind is needed (Debian: apt-get install valgrind)" >&2; exit 2; }

work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

echo "== building the tracked workloads (release) and the worker binaries"
exe="$(tracked_build -p worker -p publisher)"
[ -x "$exe" ] || { echo "tracked bench executable not found" >&2; exit 2; }

# The road rides, generated once at native speed, not in each process.
"$exe" write-rides "$work/road30"
export ROAD_FIT_DATASET="$work/road30"
"$exe" list | awk -v only="$only" 'only == "" || index($1, only)' >"$work/list"
echo "== instruction counts (valgrind --tool=callgrind), $(wc -l <"$work/list") workloads"
start=$(date +%s)
callgrind_count_all "$exe" "$work/list" "$work" >"$work/counts"
echo "(callgrind: $(($(date +%s) - start)) s)"
awk -F'\t' '{printf "  %-50s %14d instructions per run\n", $1, $4 / $2}' "$work/counts"

mkdir -p "$work/criterion"
if [ "$wall" = 1 ]; then
    echo "== wall time (criterion, information only; load: $(cut -d' ' -f1-3 /proc/loadavg))"
    "$exe" wall "$work/criterion" "$only"
fi

commit="$(git rev-parse --short=12 HEAD)"
git diff --quiet HEAD -- . ':!benches/baselines' || commit="$commit+changes"
tools="$(rustc --version); $(valgrind --version) callgrind"
mkdir -p benches/baselines
"$exe" report --counts "$work/counts" --wall "$work/criterion" --baselines benches/baselines \
    --commit "$commit" --tools "$tools" "$mode"
