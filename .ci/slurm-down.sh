#!/usr/bin/env bash
# Stops what .ci/slurm-up.sh started: slurmd and slurmctld (and munged, unless
# --daemons-only), each by the pid in its pid file. The packages and slurm.conf stay.
set -uo pipefail

STATE=${DIBBLE_SLURM_STATE:-/tmp/dibble-slurm}

stop() {
    local pidfile=$1
    [ -s "$pidfile" ] || return 0
    local pid
    pid=$(cat "$pidfile")
    if kill "$pid" 2>/dev/null; then
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    fi
    rm -f "$pidfile"
}

stop "$STATE/slurmd.pid"
stop "$STATE/slurmctld.pid"
if [ "${1:-}" != "--daemons-only" ]; then
    stop /run/munge/munged.pid
fi
echo "slurm-down: stopped"
