# Sourced by scripts/bench-baseline.sh and scripts/bench-history.sh: the
# instruction count of one tracked workload.
#
# callgrind_count EXE NAME OUT: runs `EXE run NAME` under callgrind, counting
# only inside `tracked_region` (the setup runs uninstrumented), and writes
# the line "name runs units instructions" to OUT.line (OUT.err: valgrind's
# messages).
callgrind_count() {
    local exe="$1" name="$2" out="$3" total
    valgrind --tool=callgrind --instr-atstart=no --collect-atstart=no \
        --toggle-collect='*tracked_region*' --callgrind-out-file="$out.cg" \
        "$exe" run "$name" >"$out.run" 2>"$out.err" || {
        echo "callgrind run of $name failed:" >&2
        tail -n 20 "$out.err" >&2
        return 1
    }
    total="$(awk '/^totals:/ {t = $2} /^summary:/ {s = $2} END {print (t != "" ? t : s)}' "$out.cg")"
    printf '%s\t%s\n' "$(cat "$out.run")" "$total" >"$out.line"
}

# callgrind_count_all EXE LIST DIR: every workload named in the first column
# of LIST, BENCH_JOBS (default 2) at once; prints their lines in LIST's order.
callgrind_count_all() {
    local exe="$1" list="$2" dir="$3" name
    export -f callgrind_count
    cut -f1 "$list" | xargs -P "${BENCH_JOBS:-2}" -I{} \
        bash -c 'callgrind_count "$1" "$2" "$3/$2"' _ "$exe" {} "$dir"
    while read -r name _; do cat "$dir/$name.line"; done <"$list"
}

# tracked_build [CARGO ARGS…]: builds the tracked workloads (release), and
# whatever the arguments add in the same invocation (one feature resolution,
# so the library is built once), and prints the workloads' executable.
tracked_build() {
    cargo build --release -p datasets --bench tracked --message-format=json-render-diagnostics "$@" \
        | grep -o '"executable":"[^"]*/tracked-[^"]*"' | sed 's/"executable":"//; s/"$//' | tail -n 1
}
