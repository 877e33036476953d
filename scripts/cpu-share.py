#!/usr/bin/env python3
"""The share of a run's CPU samples spent in model evaluation (README,
"Scale": where the CPU goes), over every process of the run, two ways.

By leaf symbol (a sample is evaluation when the function it was taken in
is; allocation and copying count against it wherever they are called):

    perf record -F 499 -o DATA -- coordinator fit --dataset DIR --workers 2
    perf report -i DATA --no-children --sort sym --stdio | scripts/cpu-share.py [N]

By call stack (a sample is evaluation when an evaluation function is on its
stack, so the allocations, copies, checks and library calls an evaluation
makes are evaluation, and a library routine called by the report or the
reading is not; samples with no evaluation function on their stack — also
the kernel's scheduling, process start-up, rayon's idle spinning and stacks
perf could not unwind — count against it):

    perf record -F 499 --call-graph dwarf,32768 -o DATA -- coordinator fit ...
    perf script -i DATA -F comm,ip,sym | scripts/cpu-share.py [N]

Model evaluation: the simulation kernels and discretisation (biodyn::sim),
the model's matrices, scoring and the polish (biodyn::fit::objective,
::polish, biodyn::metrics) and, by leaf only, the `fma` routine, nalgebra's
products and argmin, which those call. Everything else — the work items'
encoding, the grid's bookkeeping, loading and preprocessing, the reports,
the transport — is not. Prints the share (and, by stack, the share per
process) and the N (default 15) largest other symbols.
"""
import collections
import re
import sys

EVALUATION = re.compile(
    r"biodyn::sim::|biodyn::model::matrices|biodyn::fit::objective|biodyn::fit::polish"
    r"|biodyn::metrics"
)
# What a leaf symbol of evaluation may also be: routines only evaluation calls
# in bulk (by stack, their caller decides).
LEAF_EVALUATION = re.compile(EVALUATION.pattern + r"|^fma$|fma_with_fma|nalgebra::|argmin")
OURS = re.compile(r"biodyn::|^<?(coordinator|worker|publisher)::")


def by_leaf(lines, top):
    total = evaluation = 0.0
    other = []
    for line in lines:
        m = re.match(r"\s*([0-9.]+)%\s+\[[.k]\]\s+(.*)$", line)
        if not m:
            continue
        share, symbol = float(m.group(1)), m.group(2).strip()
        total += share
        if LEAF_EVALUATION.search(symbol):
            evaluation += share
        else:
            other.append((share, symbol))
    if total == 0:
        sys.exit("no samples on stdin (perf report --no-children --sort sym --stdio)")
    print(f"model evaluation {100 * evaluation / total:.1f} % of the samples (by leaf symbol)")
    for share, symbol in sorted(other, reverse=True)[:top]:
        print(f"  {100 * share / total:5.2f} % {symbol[:140]}")


def samples(lines):
    """(process name, frames leaf first) of each sample of `perf script`."""
    comm, frames = None, []
    for line in lines:
        if not line.strip():
            if comm is not None:
                yield comm, frames
            comm, frames = None, []
        elif line.startswith("\t") or line.startswith(" " * 8):
            parts = line.split(None, 1)
            frames.append(parts[1].strip() if len(parts) > 1 else "[unknown]")
        else:
            if comm is not None:
                yield comm, frames
            comm, frames = line.split()[0], []
    if comm is not None:
        yield comm, frames


def by_stack(lines, top):
    total = evaluation = 0
    per = collections.defaultdict(lambda: [0, 0])
    other = collections.Counter()
    for comm, frames in samples(lines):
        hit = any(EVALUATION.search(f) for f in frames)
        total += 1
        evaluation += hit
        per[comm][0] += 1
        per[comm][1] += hit
        if not hit:
            owner = next((f for f in frames if OURS.search(f)), None)
            leaf = frames[0] if frames else "[no stack]"
            other[f"{owner or 'none of ours'}  (leaf {leaf})"] += 1
    if total == 0:
        sys.exit("no samples on stdin (perf script -F comm,ip,sym of a --call-graph record)")
    print(f"model evaluation {100 * evaluation / total:.1f} % of the samples (by call stack)")
    for comm, (n, hit) in sorted(per.items(), key=lambda kv: -kv[1][0]):
        print(f"  {comm}: {100 * n / total:.1f} % of the samples, {100 * hit / n:.1f} % of them evaluation")
    for key, n in other.most_common(top):
        print(f"  {100 * n / total:5.2f} % {key[:160]}")


def main():
    top = int(sys.argv[1]) if len(sys.argv) > 1 else 15
    lines = sys.stdin.readlines()
    stacked = any(line.startswith("\t") for line in lines[:200])
    (by_stack if stacked else by_leaf)(lines, top)


main()
