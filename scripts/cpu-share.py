#!/usr/bin/env python3
"""The share of a run's CPU samples spent in model evaluation (README,
"Scale": where the CPU goes), by leaf symbol, over every process of the run.

    perf record -F 499 -o DATA -- coordinator fit --dataset DIR --workers 2
    perf report -i DATA --no-children --sort sym --stdio | scripts/cpu-share.py [N]

Model evaluation: the simulation kernels and discretisation (biodyn::sim),
the `fma` routine the scalar path calls, the model's matrices and
nalgebra's products (the discretisation's), scoring and the polish
(biodyn::fit::objective, ::polish, biodyn::metrics). Everything else —
allocation and copying wherever called, the work items' encoding, the grid's
bookkeeping, loading and preprocessing, the kernel — is not. Prints the
share and the N (default 15) largest other symbols.
"""
import re
import sys

EVALUATION = re.compile(
    r"biodyn::sim::|^fma$|fma_with_fma|biodyn::model::matrices|nalgebra::"
    r"|biodyn::fit::objective|biodyn::fit::polish|biodyn::metrics|argmin"
)
total = evaluation = 0.0
other = []
for line in sys.stdin:
    m = re.match(r"\s*([0-9.]+)%\s+\[[.k]\]\s+(.*)$", line)
    if not m:
        continue
    share, symbol = float(m.group(1)), m.group(2).strip()
    total += share
    if EVALUATION.search(symbol):
        evaluation += share
    else:
        other.append((share, symbol))
if total == 0:
    sys.exit("no samples on stdin (perf report --no-children --sort sym --stdio)")
print(f"model evaluation {100 * evaluation / total:.1f} % of the samples")
for share, symbol in sorted(other, reverse=True)[: int(sys.argv[1]) if len(sys.argv) > 1 else 15]:
    print(f"  {100 * share / total:5.2f} % {symbol[:140]}")
