#!/usr/bin/env bash
# Enlarges a wbv-dataset/1 set to N subjects for the scale figures (README,
# "Scale"): subject k is a copy of source subject k mod M (M subjects in
# SRC), renamed `S0001`…, with its trials; trial files are hard links to the
# source's (copies when SRC is on another filesystem). The result passes
# shared/tools/check_dataset.py.
#
#   scripts/scale-dataset.sh SRC N DEST [--force]
#
# DEST must not exist (`--force` replaces it).
set -euo pipefail

if [[ $# -lt 3 || $# -gt 4 || ( $# -eq 4 && "$4" != "--force" ) ]]; then
    echo "usage: $0 SRC N DEST [--force]" >&2
    exit 2
fi
src="$1"
n="$2"
dest="$3"
if ! [[ "$n" =~ ^[1-9][0-9]*$ ]]; then
    echo "$0: N must be a positive integer, got '$n'" >&2
    exit 2
fi
if [[ ! -f "$src/manifest.json" ]]; then
    echo "$0: $src/manifest.json not found (SRC must be a dataset directory)" >&2
    exit 1
fi
if [[ -e "$dest" ]]; then
    if [[ $# -eq 4 ]]; then
        rm -rf -- "$dest"
    else
        echo "$0: $dest exists; pass --force to replace it" >&2
        exit 1
    fi
fi
mkdir -p -- "$dest"

python3 - "$src" "$n" "$dest" <<'EOF'
import json, os, shutil, sys

src, n, dest = sys.argv[1], int(sys.argv[2]), sys.argv[3]
with open(os.path.join(src, "manifest.json")) as f:
    m = json.load(f)
subjects = m["subjects"]
trials_of = {s["id"]: [t for t in m["trials"] if t["subject"] == s["id"]] for s in subjects}
width = max(4, len(str(n)))
new_subjects, new_trials = [], []
for k in range(n):
    s = dict(subjects[k % len(subjects)])
    old = s["id"]
    s["id"] = f"S{k + 1:0{width}d}"
    new_subjects.append(s)
    for t in trials_of[old]:
        name = f"{s['id']}_T{t['trial']:02d}.csv"
        a, b = os.path.join(src, t["file"]), os.path.join(dest, name)
        try:
            os.link(a, b)
        except OSError:
            shutil.copyfile(a, b)
        new_trials.append({"subject": s["id"], "trial": t["trial"], "file": name})
m["name"] = f"{m['name']}-x{n}"
m["description"] = (
    f"{n} subjects copied from dataset {m['name'].rsplit('-x', 1)[0]} "
    f"(subject k = its subject k mod {len(subjects)}) by scripts/scale-dataset.sh. "
    + m.get("description", "")
)
m["subjects"], m["trials"] = new_subjects, new_trials
with open(os.path.join(dest, "manifest.json"), "w") as f:
    json.dump(m, f, indent=2)
    f.write("\n")
EOF
echo "wrote $dest: $n subjects"
