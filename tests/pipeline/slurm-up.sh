#!/usr/bin/env bash
# Starts a one-node SLURM cluster on this machine for the SLURM backend's test (tests/pipeline/slurm.sh): munge,
# slurmctld and slurmd as root, one partition `short` (the node's CPUs, 30-minute limit), requeue allowed.
# Needs Debian's slurm-wlm and munge (.ci/run installs them). Idempotent: does nothing if a controller answers.
set -euo pipefail
if sinfo -h >/dev/null 2>&1; then echo "slurm-up: a controller already answers"; exit 0; fi
[[ $(id -u) -eq 0 ]] || { echo "slurm-up: must run as root (it starts the daemons)" >&2; exit 1; }
host=$(hostname -s)
mkdir -p /run/munge /var/log/munge /var/lib/munge /var/spool/slurmctld /var/spool/slurmd /var/log/slurm /etc/slurm
chown munge:munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
[[ -s /etc/munge/munge.key ]] || mungekey --create --keyfile /etc/munge/munge.key
chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
pgrep -x munged >/dev/null || runuser -u munge -- /usr/sbin/munged || /usr/sbin/munged --force
cat > /etc/slurm/slurm.conf <<CONF
ClusterName=plugflow-ci
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ReturnToService=2
JobRequeue=1
KillWait=10
MinJobAge=600
MpiDefault=none
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=short Nodes=$host Default=YES MaxTime=30 State=UP
CONF
pgrep -x slurmctld >/dev/null || slurmctld
pgrep -x slurmd >/dev/null || slurmd
for _ in $(seq 1 30); do
  if sinfo -h -o '%T' 2>/dev/null | grep -qE 'idle|mixed|alloc'; then sinfo; exit 0; fi
  sleep 1
done
echo "slurm-up: the node did not come up; /var/log/slurm:" >&2; tail -20 /var/log/slurm/*.log >&2; exit 1
