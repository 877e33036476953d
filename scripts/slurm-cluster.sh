#!/usr/bin/env bash
# A one-node Slurm cluster from Debian's packages, for the campaign tests
# (recipe: shared/notes/SLURM.md). Run as root.
#
#   scripts/slurm-cluster.sh start BASE   # install if needed, start munge, slurmctld, slurmd
#   scripts/slurm-cluster.sh stop BASE    # cancel jobs, stop the daemons by pid, remove BASE
#
# After `start`, use the cluster with `export SLURM_CONF=BASE/etc/slurm.conf`.
# Idempotent: `start` on a running cluster and `stop` on a stopped one do nothing.
set -euo pipefail

cmd="${1:-}"
base="${2:-}"
if [[ -z "$cmd" || -z "$base" ]]; then
    echo "usage: $0 start|stop BASE" >&2
    exit 2
fi
base="$(realpath -m "$base")"
export SLURM_CONF="$base/etc/slurm.conf"
sock="$base/munge/munge.socket"

# Waits up to $1 tenths of a second for command "${@:2}" to succeed.
wait_for() {
    local n="$1"
    shift
    for ((i = 0; i < n; i++)); do
        if "$@" >/dev/null 2>&1; then return 0; fi
        sleep 0.1
    done
    return 1
}

pid_of() { [[ -s "$1" ]] && cat "$1"; }
running() { local p; p="$(pid_of "$1" || true)"; [[ -n "$p" ]] && kill -0 "$p" 2>/dev/null; }

# Stops the daemon whose pid file is $1, waiting for it to exit.
stop_pid() {
    local p
    p="$(pid_of "$1" || true)"
    [[ -n "$p" ]] || return 0
    kill "$p" 2>/dev/null || return 0
    for ((i = 0; i < 100; i++)); do
        kill -0 "$p" 2>/dev/null || return 0
        sleep 0.1
    done
    kill -9 "$p" 2>/dev/null || true
}

start() {
    if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null || ! command -v sbatch >/dev/null; then
        [[ "$(id -u)" == 0 ]] || { echo "installing Slurm needs root" >&2; exit 1; }
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq --no-install-recommends slurmctld slurmd slurm-client munge >/dev/null
    fi
    if running "$base/state/slurmctld.pid" && running "$base/state/slurmd.pid"; then
        echo "cluster already running at $base"
        return 0
    fi
    mkdir -p "$base"/{etc,munge,state,spool,log}
    # munged refuses a socket below a directory others cannot traverse
    # (mktemp -d makes 0700 ones): name the directory instead of failing later.
    local d="$base"
    while [[ "$d" != / ]]; do
        if [[ "$(( 0$(stat -c %a "$d") & 01 ))" == 0 ]]; then
            echo "munge needs execute permission for all on $d (try: chmod o+x '$d')" >&2
            exit 1
        fi
        d="$(dirname "$d")"
    done
    chmod 711 "$base/munge"
    [[ -s "$base/munge/munge.key" ]] || mungekey --create --keyfile="$base/munge/munge.key"
    chmod 600 "$base/munge/munge.key"
    if ! running "$base/munge/munged.pid"; then
        munged --key-file="$base/munge/munge.key" --socket="$sock" \
            --pid-file="$base/munge/munged.pid" --log-file="$base/log/munged.log" \
            --seed-file="$base/munge/munged.seed"
    fi
    wait_for 50 bash -c "munge -S '$sock' -n | unmunge -S '$sock'"
    local host cpus mem cfg
    host="$(hostname -s)"
    cpus="$(nproc)"
    mem=$(( $(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo) - 512 ))
    # slurmd -C gives the node's socket/core layout (silences a warning).
    cfg="$(slurmd -C 2>/dev/null | head -n1 | grep -o 'CPUs=.*ThreadsPerCore=[0-9]*' || echo "CPUs=$cpus")"
    cat >"$SLURM_CONF" <<CONF
ClusterName=ci
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
ReturnToService=2
MailProg=/bin/true
SlurmctldPidFile=$base/state/slurmctld.pid
SlurmdPidFile=$base/state/slurmd.pid
StateSaveLocation=$base/state
SlurmdSpoolDir=$base/spool
SlurmctldLogFile=$base/log/slurmctld.log
SlurmdLogFile=$base/log/slurmd.log
SlurmdTimeout=30
InactiveLimit=0
MinJobAge=300
KillWait=5
NodeName=$host $cfg RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
    running "$base/state/slurmctld.pid" || slurmctld -i
    running "$base/state/slurmd.pid" || slurmd
    if ! wait_for 300 bash -c "sinfo -h -o %T | grep -qx idle"; then
        echo "the node did not become idle; logs in $base/log" >&2
        exit 1
    fi
    echo "cluster up at $base: export SLURM_CONF=$SLURM_CONF"
}

stop() {
    [[ -d "$base" ]] || return 0
    if running "$base/state/slurmctld.pid"; then
        scancel --full --quiet --user=root 2>/dev/null || true
        wait_for 100 bash -c '[ -z "$(squeue -h 2>/dev/null)" ]' || true
    fi
    stop_pid "$base/state/slurmd.pid"
    stop_pid "$base/state/slurmctld.pid"
    stop_pid "$base/munge/munged.pid"
    rm -rf "$base"
    echo "cluster at $base stopped"
}

case "$cmd" in
    start) start ;;
    stop) stop ;;
    *) echo "usage: $0 start|stop BASE" >&2; exit 2 ;;
esac
