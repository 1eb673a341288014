#!/usr/bin/env bash
# A real single-node SLURM cluster on this machine, for running the pipeline through
# snakemake-executor-plugin-slurm (profiles/slurm) and for tests/test_cluster.py.
#
#   workflow/cluster/local-slurm.sh start    install if missing, configure, start (idempotent)
#   workflow/cluster/local-slurm.sh status   exit 0 when every daemon runs and the node is up
#   workflow/cluster/local-slurm.sh stop     stop the daemons this script started (pid files)
#
# Runs as root (it installs Debian packages and starts slurmd). What it starts, in order:
#   munged      its key under the state directory, on the default socket $MUNGE_SOCKET (a
#               munged already serving that socket is used instead, and left alone by stop)
#   mariadbd    private data directory, TCP on 127.0.0.1:$TQPIPE_SLURM_DB_PORT only
#   slurmdbd    the accounting database's daemon: sacct, which the executor plugin polls for
#               job states, answers from it (and keeps the jobs after squeue has forgotten them)
#   slurmctld   controller, one partition "main" (default) with the one node
#   slurmd      the node, CPUs and RealMemory as `slurmd -C` reads them on this machine
# Every file lives in the state directory $TQPIPE_SLURM_STATE (default /var/lib/tqpipe-slurm):
#   etc/slurm.conf, etc/slurmdbd.conf   the configuration written by `start`
#   run/*.pid                           the pid files `stop` uses (nothing else is killed)
#   log/*.log                           daemon logs; log/jobcomp.log the controller's job log
#   munge/, mysql/, spool/              munge key and seed, database, daemon state
# Client commands (sbatch, squeue, sacct) find the configuration through /etc/slurm/slurm.conf,
# which `start` makes a link to etc/slurm.conf when that path is free (a link `stop` removes);
# when it is taken, export SLURM_CONF=$TQPIPE_SLURM_STATE/etc/slurm.conf (`status` says so).
set -euo pipefail

STATE=${TQPIPE_SLURM_STATE:-/var/lib/tqpipe-slurm}
DB_PORT=${TQPIPE_SLURM_DB_PORT:-3307}
CLUSTER=tqpipe
ACCOUNT=tqpipe
PARTITION=main
CONF=$STATE/etc/slurm.conf
DBD_CONF=$STATE/etc/slurmdbd.conf
# the default socket: with Slurm 22.05, sacctmgr's connection to slurmdbd used it even where
# slurm.conf and slurmdbd.conf named another one (AuthInfo=socket=)
MUNGE_SOCKET=/run/munge/munge.socket.2
DB_SOCKET=$STATE/run/mariadbd.sock
SYSTEM_CONF=/etc/slurm/slurm.conf
CONF_CHANGED=0
export SLURM_CONF=$CONF

say() { echo "local-slurm: $*"; }
die() { echo "local-slurm: ERROR: $*" >&2; exit 1; }

# ---- pid files: a daemon is "ours" when its pid file names a live process of that program
pid_of() {  # prints the pid of daemon $1 (pid file run/$1.pid) when it is alive, else nothing
    local file=$STATE/run/$1.pid pid
    [ -s "$file" ] || return 0
    pid=$(tr -d '[:space:]' <"$file")
    [[ "$pid" =~ ^[0-9]+$ ]] || return 0
    if [ -r "/proc/$pid/comm" ] && [ "$(cat "/proc/$pid/comm")" = "$1" ]; then echo "$pid"; fi
}

wait_for() {  # wait_for SECONDS DESCRIPTION COMMAND...: poll COMMAND until it succeeds
    local seconds=$1 what=$2; shift 2
    local end=$((SECONDS + seconds))
    while ((SECONDS < end)); do
        if "$@" >/dev/null 2>&1; then return 0; fi
        sleep 0.5
    done
    die "$what did not come up within ${seconds}s; see $STATE/log/"
}

stop_daemon() {
    local name=$1 pid i
    pid=$(pid_of "$name")
    if [ -z "$pid" ]; then rm -f "$STATE/run/$name.pid"; return 0; fi
    say "stopping $name (pid $pid)"
    kill -TERM "$pid"
    for ((i = 0; i < 60; i++)); do
        [ -d "/proc/$pid" ] || break
        sleep 0.5
    done
    if [ -d "/proc/$pid" ]; then say "$name (pid $pid) ignored SIGTERM for 30 s, sending SIGKILL"; kill -KILL "$pid"; fi
    rm -f "$STATE/run/$name.pid"
}

# ---- install ------------------------------------------------------------------------------
install_packages() {
    local missing=() cmd
    for cmd in munged slurmctld slurmd sbatch sacct sacctmgr slurmdbd mariadbd mariadb-install-db; do
        command -v "$cmd" >/dev/null 2>&1 || missing+=("$cmd")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    [ "$(id -u)" -eq 0 ] || die "missing ${missing[*]} and not root: cannot apt-get install them"
    say "installing slurm-wlm munge slurmdbd mariadb-server (missing: ${missing[*]})"
    export DEBIAN_FRONTEND=noninteractive
    # no recommends: they are slurm-wlm's optional plugins and their -dev packages
    local packages=(slurm-wlm munge slurmdbd mariadb-server)
    apt-get install -y -q --no-install-recommends "${packages[@]}" \
        || { apt-get update -q && apt-get install -y -q --no-install-recommends "${packages[@]}"; }
}

# ---- configuration --------------------------------------------------------------------------
write_configs() {
    mkdir -p "$STATE"/{etc,run,log,spool/ctld,spool/d,munge,mysql}
    chmod 700 "$STATE/munge"
    [ -s "$STATE/munge/munge.key" ] || { dd if=/dev/urandom of="$STATE/munge/munge.key" bs=1024 count=1 status=none; }
    chmod 400 "$STATE/munge/munge.key"
    [ -s "$STATE/etc/db.pass" ] || { (umask 077; head -c 18 /dev/urandom | base64 | tr -d '/+=' >"$STATE/etc/db.pass"); }

    local node host cpus mem
    node=$(slurmd -C | head -1) || die "slurmd -C could not read this machine's hardware"
    host=$(hostname -s)
    cpus=$(sed -n 's/.* CPUs=\([0-9]*\).*/\1/p' <<<"$node")
    mem=$(sed -n 's/.* RealMemory=\([0-9]*\).*/\1/p' <<<"$node")
    [ -n "$cpus" ] && [ -n "$mem" ] || die "could not parse CPUs/RealMemory from 'slurmd -C': $node"
    # slurmd -C names the node after this host; NodeAddr pins it to the loopback
    node=${node/NodeName=$host /NodeName=$host NodeAddr=127.0.0.1 }

    cat >"$CONF.new" <<EOF
# written by workflow/cluster/local-slurm.sh: this machine's $cpus CPUs and $mem MB
ClusterName=$CLUSTER
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$STATE/spool/ctld
SlurmdSpoolDir=$STATE/spool/d
SlurmctldPidFile=$STATE/run/slurmctld.pid
SlurmdPidFile=$STATE/run/slurmd.pid
SlurmctldLogFile=$STATE/log/slurmctld.log
SlurmdLogFile=$STATE/log/slurmd.log
# no cgroups on a container or laptop: track processes by parent, no task binding
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
# cores and memory are consumable: jobs share the node as their --cpus-per-task/--mem allow
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
# a job's memory beyond --mem is not enforced (no cgroups); the request only schedules
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=127.0.0.1
# keep sbatch --comment (the plugin writes rule_<rule>_wildcards_<values> there) for sacct
AccountingStoreFlags=job_comment
JobAcctGatherType=jobacct_gather/linux
JobAcctGatherFrequency=30
JobCompType=jobcomp/filetxt
JobCompLoc=$STATE/log/jobcomp.log
MinJobAge=300
InactiveLimit=0
KillWait=30
Waittime=0
SlurmctldTimeout=120
SlurmdTimeout=300
$node
PartitionName=$PARTITION Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
    if [ -f "$CONF" ] && cmp -s "$CONF.new" "$CONF"; then
        rm "$CONF.new"
    else
        mv "$CONF.new" "$CONF"
        CONF_CHANGED=1
    fi

    (umask 077; cat >"$DBD_CONF" <<EOF
# written by workflow/cluster/local-slurm.sh
AuthType=auth/munge
DbdHost=localhost
DbdAddr=127.0.0.1
SlurmUser=root
LogFile=$STATE/log/slurmdbd.log
PidFile=$STATE/run/slurmdbd.pid
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=$DB_PORT
StorageUser=slurm
StoragePass=$(cat "$STATE/etc/db.pass")
StorageLoc=slurm_acct_db
EOF
)
    chmod 600 "$DBD_CONF"

    if [ -L "$SYSTEM_CONF" ] && [ "$(readlink "$SYSTEM_CONF")" = "$CONF" ]; then
        :
    elif [ ! -e "$SYSTEM_CONF" ] && [ ! -L "$SYSTEM_CONF" ]; then
        mkdir -p "$(dirname "$SYSTEM_CONF")"
        ln -s "$CONF" "$SYSTEM_CONF"
    else
        say "$SYSTEM_CONF exists and is not ours: clients need 'export SLURM_CONF=$CONF'"
    fi
}

# ---- daemons --------------------------------------------------------------------------------
munge_answers() { timeout 10 munge -S "$MUNGE_SOCKET" -n | timeout 10 unmunge -S "$MUNGE_SOCKET"; }

start_munge() {
    [ -n "$(pid_of munged)" ] && return 0
    if munge_answers >/dev/null 2>&1; then
        say "using the munged already serving $MUNGE_SOCKET (not ours: stop leaves it running)"
        return 0
    fi
    mkdir -p "$(dirname "$MUNGE_SOCKET")"
    chmod 755 "$(dirname "$MUNGE_SOCKET")"
    munged --socket="$MUNGE_SOCKET" --key-file="$STATE/munge/munge.key" \
        --pid-file="$STATE/run/munged.pid" --log-file="$STATE/log/munged.log" \
        --seed-file="$STATE/munge/munged.seed" --force
    wait_for 15 munged munge_answers
}

db() { mariadb --socket="$DB_SOCKET" --connect-timeout=5 -u root "$@"; }

start_mariadb() {
    if [ -z "$(pid_of mariadbd)" ]; then
        if [ ! -d "$STATE/mysql/mysql" ]; then
            say "initialising the accounting database in $STATE/mysql"
            mariadb-install-db --no-defaults --datadir="$STATE/mysql" --user=root \
                --auth-root-authentication-method=socket >"$STATE/log/mariadb-install.log" 2>&1 \
                || die "mariadb-install-db failed; see $STATE/log/mariadb-install.log"
        fi
        # setsid + nohup: the server outlives this script; its own pid file is the handle
        setsid nohup mariadbd --no-defaults --datadir="$STATE/mysql" --user=root \
            --socket="$DB_SOCKET" --pid-file="$STATE/run/mariadbd.pid" \
            --port="$DB_PORT" --bind-address=127.0.0.1 \
            --log-error="$STATE/log/mariadb.log" --innodb-buffer-pool-size=64M \
            </dev/null >/dev/null 2>&1 &
        wait_for 60 mariadbd db -e "SELECT 1"
    fi
    local pass
    pass=$(cat "$STATE/etc/db.pass")
    db -e "CREATE DATABASE IF NOT EXISTS slurm_acct_db;
           CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY '$pass';
           ALTER USER 'slurm'@'127.0.0.1' IDENTIFIED BY '$pass';
           GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';"
}

start_slurmdbd() {
    [ -n "$(pid_of slurmdbd)" ] && return 0
    slurmdbd
    wait_for 60 slurmdbd timeout 10 sacctmgr -n list cluster
}

register_accounting() {
    [ -n "$(sacctmgr -n -P list cluster "$CLUSTER" format=cluster)" ] \
        || sacctmgr -i add cluster "$CLUSTER" >/dev/null
    [ -n "$(sacctmgr -n -P list account "$ACCOUNT" format=account)" ] \
        || sacctmgr -i add account "$ACCOUNT" Cluster="$CLUSTER" Description="tqpipe pipeline" Organization=tqpipe >/dev/null
    [ -n "$(sacctmgr -n -P list assoc user=root account="$ACCOUNT" format=account)" ] \
        || sacctmgr -i add user root Account="$ACCOUNT" Cluster="$CLUSTER" >/dev/null
}

node_up() {  # the node answers and takes jobs
    local state
    state=$(timeout 10 sinfo -h -N -o '%T' 2>/dev/null | head -1)
    [[ "$state" =~ ^(idle|mixed|allocated|completing) ]]
}

start_slurm() {
    if [ -z "$(pid_of slurmctld)" ]; then
        slurmctld
    elif [ "$CONF_CHANGED" -eq 1 ]; then
        say "slurm.conf changed while the cluster ran: scontrol reconfigure"
        scontrol reconfigure
    fi
    wait_for 30 slurmctld timeout 10 scontrol ping
    if [ -z "$(pid_of slurmd)" ]; then slurmd; fi
    wait_for 60 "the node (slurmd)" node_up
}

start() {
    [ "$(id -u)" -eq 0 ] || die "run as root: slurmd and the package install need it"
    install_packages
    write_configs
    start_munge
    start_mariadb
    start_slurmdbd
    register_accounting
    start_slurm
    # a node drained by an earlier run (e.g. one killed mid-job) is put back in service
    if sinfo -h -N -o '%T' | grep -Eq 'drain|down'; then
        scontrol update NodeName="$(hostname -s)" State=RESUME
    fi
    say "up: $(sinfo -h -N -o '%N %T cpus=%c mem=%mMB partition=%P')"
    say "state and logs in $STATE (account $ACCOUNT, partition $PARTITION)"
}

status() {
    local ok=0 name pid
    for name in munged mariadbd slurmdbd slurmctld slurmd; do
        pid=$(pid_of "$name")
        if [ -n "$pid" ]; then say "$name running (pid $pid)"; else say "$name NOT running"; ok=1; fi
    done
    if [ $ok -eq 0 ]; then
        if node_up; then say "node: $(sinfo -h -N -o '%N %T cpus=%c mem=%mMB')"; else say "node not up"; ok=1; fi
    fi
    [ -e "$SYSTEM_CONF" ] && [ "$(readlink "$SYSTEM_CONF" || true)" != "$CONF" ] \
        && say "clients need: export SLURM_CONF=$CONF"
    return $ok
}

stop() {
    local name
    for name in slurmd slurmctld slurmdbd mariadbd munged; do stop_daemon "$name"; done
    if [ -L "$SYSTEM_CONF" ] && [ "$(readlink "$SYSTEM_CONF")" = "$CONF" ]; then rm -f "$SYSTEM_CONF"; fi
    say "stopped (state kept in $STATE; remove it for a fresh start)"
}

case "${1:-}" in
    start) start ;;
    stop) stop ;;
    status) status ;;
    *) echo "usage: $0 start|stop|status" >&2; exit 2 ;;
esac
