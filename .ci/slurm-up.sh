#!/usr/bin/env bash
# Brings up a one-node Slurm cluster on this machine, for the Slurm backend's integration
# test (tests/slurm): installs slurm-wlm and munge from the Debian packages if they are
# missing, writes a slurm.conf for this machine (its hostname and CPUs, as `slurmd -C`
# reports them), creates a munge key if there is none, starts munged, slurmctld and slurmd
# directly (no systemd) and waits until `sinfo` shows the node idle. Needs root. Nothing
# beyond this machine is contacted but the Debian package mirror.
#
# Exit status: 0 when the cluster is up, 2 when the packages cannot be installed (the test
# is then skipped), 1 on any other failure. `.ci/slurm-down.sh` stops what this started.
set -euo pipefail

STATE=${DIBBLE_SLURM_STATE:-/tmp/dibble-slurm}
CONF=/etc/slurm/slurm.conf
# The mark of a slurm.conf this script wrote: any other one is left alone.
MARK="# written by dibble .ci/slurm-up.sh"
mkdir -p "$STATE"

node_idle() {
    [ "$(sinfo -h -o %T 2>/dev/null | head -n1)" = "idle" ]
}

if command -v sinfo >/dev/null && node_idle; then
    echo "slurm-up: the cluster is already up"
    exit 0
fi

if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    echo "slurm-up: installing slurm-wlm and munge (log: $STATE/apt.log)"
    if ! { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends slurm-wlm munge; } >"$STATE/apt.log" 2>&1; then
        echo "slurm-up: cannot install slurm-wlm and munge from the Debian packages (see $STATE/apt.log)"
        exit 2
    fi
fi

# The munge key authenticates the daemons and the commands to each other.
if [ ! -s /etc/munge/munge.key ]; then
    mkdir -p /etc/munge
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
fi
chown munge:munge /etc/munge/munge.key 2>/dev/null || true
chmod 400 /etc/munge/munge.key
mkdir -p /run/munge /var/lib/munge /var/log/munge
chown munge:munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
if ! munge -n >/dev/null 2>&1; then
    if id munge >/dev/null 2>&1; then
        runuser -u munge -- /usr/sbin/munged
    else
        /usr/sbin/munged --force
    fi
    for _ in $(seq 50); do munge -n >/dev/null 2>&1 && break; sleep 0.2; done
    munge -n >/dev/null 2>&1 || { echo "slurm-up: munged did not start"; exit 1; }
fi

if [ -e "$CONF" ] && ! grep -qF "$MARK" "$CONF"; then
    echo "slurm-up: $CONF exists and was not written by this script; not touching it"
    exit 1
fi
mkdir -p /etc/slurm "$STATE/ctld" "$STATE/d"
# This node as slurmd sees it (hostname, CPUs, sockets, cores, memory).
NODE=$(slurmd -C | head -n1)
cat >"$CONF" <<CONF
$MARK
ClusterName=dibble-ci
SlurmctldHost=$(hostname -s)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$STATE/ctld
SlurmdSpoolDir=$STATE/d
SlurmctldPidFile=$STATE/slurmctld.pid
SlurmdPidFile=$STATE/slurmd.pid
SlurmctldLogFile=$STATE/slurmctld.log
SlurmdLogFile=$STATE/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
MpiDefault=none
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
$NODE State=UNKNOWN
PartitionName=debug Nodes=$(hostname -s) Default=YES MaxTime=INFINITE State=UP
CONF

# A daemon left over from an earlier start is stopped first (by its pid file).
"$(dirname "$0")/slurm-down.sh" --daemons-only >/dev/null 2>&1 || true
slurmctld
slurmd
for _ in $(seq 120); do
    node_idle && break
    sleep 0.5
done
if ! node_idle; then
    echo "slurm-up: the node did not come up idle:"
    sinfo -N -l || true
    tail -n 20 "$STATE/slurmctld.log" "$STATE/slurmd.log" || true
    exit 1
fi
echo "slurm-up: $(sinfo -h -o '%N %c CPUs %T') (partition $(sinfo -h -o %P))"
