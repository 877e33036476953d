#!/usr/bin/env bash
# The scale figures of the README ("Scale"): one `coordinator fit` on
# DATASET with W workers, its wall and CPU time (`/usr/bin/time -v`) and the
# peak resident memory of every process of the run — the coordinator, the
# publisher and each worker — from /proc/PID/status VmHWM, polled every
# 0.1 s over the coordinator's descendants (`time -v` alone gives only the
# largest process of the tree).
#
#   scripts/scale-bench.sh COORDINATOR DATASET W [more coordinator fit options]
#
# Prints one line: subjects, workers, wall s, user s, sys s, then the peak
# RSS in MB of the coordinator, the publisher and the largest worker.
set -euo pipefail

if [[ $# -lt 3 ]]; then
    echo "usage: $0 COORDINATOR DATASET W [coordinator fit options]" >&2
    exit 2
fi
bin="$1"
data="$2"
workers="$3"
shift 3
tmp="$(mktemp -d)"
trap 'rm -rf -- "$tmp"' EXIT

/usr/bin/time -v -o "$tmp/time" "$bin" fit --dataset "$data" --workers "$workers" \
    --out "$tmp/report.json" "$@" >/dev/null 2>"$tmp/stderr" &
timer=$!

python3 - "$timer" "$tmp/peaks" <<'EOF'
import os, sys, time

timer, out = int(sys.argv[1]), sys.argv[2]
peak = {}  # pid -> (role, VmHWM kB)

def children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(c) for c in f.read().split()]
    except OSError:
        return []

def hwm(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        return None

def role(pid):
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            args = f.read().split(b"\0")
    except OSError:
        return None
    for r in (b"publisher", b"worker"):
        if r in args[1:2]:
            return r.decode()
    return "coordinator"

while os.path.exists(f"/proc/{timer}"):
    todo, seen = children(timer), []
    while todo:
        p = todo.pop()
        seen.append(p)
        todo.extend(children(p))
    for p in seen:
        # Role read before and after: a child between fork and exec still
        # shows the coordinator's memory under the coordinator's name.
        r, h, r2 = role(p), hwm(p), role(p)
        if h is not None and r is not None and r == r2:
            peak[p] = (r, max(h, peak.get(p, (r, 0))[1]))
    time.sleep(0.1)
with open(out, "w") as f:
    for r in ("coordinator", "publisher", "worker"):
        kb = [k for (q, k) in peak.values() if q == r]
        f.write(f"{r} {max(kb) / 1024 if kb else float('nan'):.1f} {len(kb)}\n")
EOF
wait "$timer" || { cat "$tmp/stderr" >&2; exit 1; }

field() { grep -F "$1" "$tmp/time" | awk -F': ' '{print $2}'; }
wall="$(field 'Elapsed (wall clock)')"
secs="$(echo "$wall" | awk -F: '{ if (NF == 3) print $1 * 3600 + $2 * 60 + $3; else print $1 * 60 + $2 }')"
subjects="$(python3 -c 'import json, sys; print(len(json.load(open(sys.argv[1]))["subjects"]))' "$tmp/report.json")"
read -r _ coord _ < <(grep '^coordinator' "$tmp/peaks")
read -r _ publ npubl < <(grep '^publisher' "$tmp/peaks")
read -r _ work nwork < <(grep '^worker' "$tmp/peaks")
echo "subjects $subjects workers $workers wall_s $secs user_s $(field 'User time') sys_s $(field 'System time') \
peak_rss_mb coordinator $coord publisher $publ (of $npubl) worker $work (of $nwork)"
