#!/usr/bin/env bash
# A single-node Slurm on this machine (munge + slurmctld + slurmd on localhost), for testing
# the cluster path: `local-cluster.sh start` writes its config and state under $STATE (default
# /tmp/modskill-slurm) and waits until the node takes jobs; `local-cluster.sh stop` ends it.
# Commands that talk to it need SLURM_CONF=$STATE/slurm.conf (start prints the line).
# Needs Debian's slurmctld, slurmd, slurm-client and munge; installs them (apt) when missing.
set -euo pipefail
state=${STATE:-/tmp/modskill-slurm}
conf="$state/slurm.conf"
cmd=${1:?usage: local-cluster.sh start|stop}

install() {
    command -v slurmctld >/dev/null && command -v slurmd >/dev/null && command -v sbatch >/dev/null \
        && command -v munged >/dev/null && return
    echo "local-cluster: installing slurmctld slurmd slurm-client munge (apt)"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurmctld slurmd slurm-client munge >/dev/null
}

stop() {
    for pidfile in "$state"/slurmd.pid "$state"/slurmctld.pid "$state"/munged.pid; do
        [ -f "$pidfile" ] && kill "$(cat "$pidfile")" 2>/dev/null || true
        rm -f "$pidfile"
    done
}

start() {
    install
    stop
    mkdir -p "$state"/{ctld,spool,munge}
    chmod 700 "$state/munge"
    # munge: a key of our own, its socket and pid under $state.
    [ -f "$state/munge/munge.key" ] || dd if=/dev/urandom of="$state/munge/munge.key" bs=1024 count=1 status=none
    chmod 400 "$state/munge/munge.key"
    munged --force --key-file="$state/munge/munge.key" --socket="$state/munge/munge.socket" \
        --pid-file="$state/munged.pid" --log-file="$state/munged.log" --seed-file="$state/munge/munge.seed"
    host=$(hostname -s)
    cpus=$(nproc)
    memory=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 1024 ))
    cat > "$conf" <<CONF
ClusterName=modskill-local
SlurmctldHost=$host
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$state/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/slurmctld.log
SlurmdLogFile=$state/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
NodeName=$host CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=local Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
    export SLURM_CONF="$conf"
    slurmctld -c -f "$conf"
    slurmd -f "$conf"
    for _ in $(seq 60); do
        if sinfo -h -o '%T' 2>/dev/null | grep -qx idle; then
            echo "local-cluster: up (export SLURM_CONF=$conf)"
            return
        fi
        sleep 1
    done
    echo "local-cluster: the node did not come up; logs in $state" >&2
    tail -5 "$state"/slurmctld.log "$state"/slurmd.log >&2 || true
    exit 1
}

case "$cmd" in
    start) start ;;
    stop) stop; echo "local-cluster: stopped" ;;
    *) echo "usage: local-cluster.sh start|stop" >&2; exit 2 ;;
esac
