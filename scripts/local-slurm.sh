#!/usr/bin/env bash
# A one-node SLURM with accounting on this machine, for trying and testing sweeps through
# hydra/launcher=slurm before sending them to a real cluster (Debian, root, no systemd needed).
#
#   scripts/local-slurm.sh up       install the packages if missing, start munge, MariaDB,
#                                   slurmdbd, slurmctld and slurmd (each only if not running)
#   scripts/local-slurm.sh status   the daemons, the node, the queue
#   scripts/local-slurm.sh down     cancel the cluster's jobs, stop the daemons this script started
#   scripts/local-slurm.sh env      the line that points SLURM's commands at this cluster:
#                                   eval "$(scripts/local-slurm.sh env)"
#
# Everything lives in one directory, ${LOCAL_SLURM_DIR:-/tmp/qdrl-slurm}: etc/ (slurm.conf,
# slurmdbd.conf), run/ (pid files), log/ (every daemon's log), and the state of slurmctld,
# slurmd and the accounting database. `up` and `down` are idempotent. Ports (change them if
# another SLURM runs here): SLURMCTLD_PORT 6817, SLURMD_PORT 6818, SLURMDBD_PORT 6819,
# MARIADB_PORT 3307 (a MariaDB of its own, data in the directory; the system's is not touched).
# Facts behind the configuration: a single-node slurm-wlm 22.05 as found on these machines.
set -euo pipefail

DIR=${LOCAL_SLURM_DIR:-/tmp/qdrl-slurm}
CLUSTER=${LOCAL_SLURM_CLUSTER:-local}
SLURMCTLD_PORT=${SLURMCTLD_PORT:-6817}
SLURMD_PORT=${SLURMD_PORT:-6818}
SLURMDBD_PORT=${SLURMDBD_PORT:-6819}
MARIADB_PORT=${MARIADB_PORT:-3307}
HOST=$(hostname -s)
export SLURM_CONF="$DIR/etc/slurm.conf"
PACKAGES=(slurm-wlm munge slurmdbd mariadb-server)
CONF_CHANGED=0

log() { echo "local-slurm: $*" >&2; }
die() { echo "local-slurm: error: $*" >&2; exit 1; }

# pid of a daemon whose pid file is in run/ and which is still alive, else nothing
alive() {
  local pidfile="$DIR/run/$1.pid" pid
  [[ -s $pidfile ]] || return 1
  pid=$(<"$pidfile")
  [[ $pid =~ ^[0-9]+$ ]] && kill -0 "$pid" 2>/dev/null && echo "$pid"
}

# wait up to $1 seconds for the command after it to succeed
wait_for() {
  local seconds=$1; shift
  local deadline=$((SECONDS + seconds))
  until "$@" >/dev/null 2>&1; do
    ((SECONDS < deadline)) || return 1
    sleep 0.5
  done
}

install_packages() {
  local missing=()
  for cmd in slurmctld slurmd slurmdbd munged mariadbd sacct; do
    command -v "$cmd" >/dev/null || missing+=("$cmd")
  done
  ((${#missing[@]} == 0)) && return 0
  [[ $(id -u) == 0 ]] || die "not root: cannot install ${PACKAGES[*]} (missing: ${missing[*]})"
  command -v apt-get >/dev/null || die "no apt-get: install ${PACKAGES[*]} by hand (missing: ${missing[*]})"
  log "installing ${PACKAGES[*]} (missing: ${missing[*]})"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${PACKAGES[@]}" >"$DIR/log/apt.log" 2>&1 \
    || { apt-get update -q >>"$DIR/log/apt.log" 2>&1 \
         && DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${PACKAGES[@]}" >>"$DIR/log/apt.log" 2>&1; } \
    || die "apt-get install failed; see $DIR/log/apt.log"
}

write_configs() {
  local node cpus mem
  node=$(slurmd -C | head -1) || die "slurmd -C failed"
  cpus=$(sed -n 's/.* CPUs=\([0-9]*\).*/\1/p' <<<"$node")
  mem=$(sed -n 's/.*RealMemory=\([0-9]*\).*/\1/p' <<<"$node")
  mem=$((mem * 95 / 100))  # a little under what slurmd sees, or the node is drained
  # the node's CPU layout as slurmd -C reports it (Boards, sockets, cores, threads)
  local layout
  layout=$(grep -o 'Boards=[0-9]* SocketsPerBoard=[0-9]* CoresPerSocket=[0-9]* ThreadsPerCore=[0-9]*' <<<"$node")
  cat >"$DIR/etc/slurm.conf.new" <<EOF
# written by scripts/local-slurm.sh; rewritten at each "up"
ClusterName=$CLUSTER
SlurmctldHost=$HOST
SlurmctldPort=$SLURMCTLD_PORT
SlurmdPort=$SLURMD_PORT
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
# a requeued job restarts in 20-45 s instead of about 2.5 min
AuthInfo=cred_expire=10
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
AccountingStoragePort=$SLURMDBD_PORT
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
SchedulerType=sched/backfill
# schedule every few seconds, not every 30-60 s: a requeued job restarts as soon as it may
SchedulerParameters=bf_interval=5,sched_interval=5
KillWait=30
MinJobAge=300
InactiveLimit=0
MailProg=/bin/true
SlurmctldPidFile=$DIR/run/slurmctld.pid
SlurmdPidFile=$DIR/run/slurmd.pid
SlurmdSpoolDir=$DIR/spool
StateSaveLocation=$DIR/state
SlurmctldLogFile=$DIR/log/slurmctld.log
SlurmdLogFile=$DIR/log/slurmd.log
NodeName=$HOST CPUs=$cpus $layout RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
  if ! cmp -s "$DIR/etc/slurm.conf.new" "$DIR/etc/slurm.conf"; then CONF_CHANGED=1; fi
  mv "$DIR/etc/slurm.conf.new" "$DIR/etc/slurm.conf"
  (umask 077 && cat >"$DIR/etc/slurmdbd.conf" <<EOF
# written by scripts/local-slurm.sh
AuthType=auth/munge
DbdHost=localhost
DbdPort=$SLURMDBD_PORT
SlurmUser=root
StorageType=accounting_storage/mysql
StorageHost=127.0.0.1
StoragePort=$MARIADB_PORT
StorageUser=slurm
StoragePass=slurm
StorageLoc=slurm_acct_db
LogFile=$DIR/log/slurmdbd.log
PidFile=$DIR/run/slurmdbd.pid
EOF
  )
  chmod 600 "$DIR/etc/slurmdbd.conf"
}

# Plain `sbatch`, `sacct`, ... read /etc/slurm/slurm.conf: point it at ours unless the
# machine has a slurm.conf of its own (then SLURM_CONF must be exported: see `env`).
link_client_config() {
  local etc=/etc/slurm/slurm.conf
  mkdir -p /etc/slurm
  if [[ -L $etc || ! -e $etc ]]; then
    ln -sfn "$DIR/etc/slurm.conf" "$etc"
  elif [[ $(readlink -f "$etc") != "$DIR/etc/slurm.conf" ]]; then
    log "$etc belongs to another SLURM; run: eval \"\$($0 env)\""
  fi
}

munge_works() { munge -n 2>/dev/null | unmunge >/dev/null 2>&1; }

start_munge() {
  if munge_works; then return 0; fi  # already running (ours or the system's)
  install -d -o munge -g munge -m 0755 /run/munge
  install -d -o munge -g munge -m 0700 /var/lib/munge /var/log/munge "$DIR/munge"
  [[ -s /etc/munge/munge.key ]] || die "no /etc/munge/munge.key (apt-get install munge creates it)"
  runuser -u munge -- munged --pid-file="$DIR/munge/munged.pid" --log-file="$DIR/munge/munged.log" \
    || die "munged did not start; see $DIR/munge/munged.log"
  wait_for 10 munge_works || die "munge -n | unmunge fails; see $DIR/munge/munged.log"
  ln -sfn "$DIR/munge/munged.pid" "$DIR/run/munged.pid"
  log "munged started (pid $(<"$DIR/munge/munged.pid"))"
}

mysql_cmd() { mariadb --protocol=tcp -h 127.0.0.1 -P "$MARIADB_PORT" -u root "$@"; }

start_mariadb() {
  if alive mariadb >/dev/null; then return 0; fi
  if [[ ! -d $DIR/mysql/mysql ]]; then
    mariadb-install-db --user=root --datadir="$DIR/mysql" --auth-root-authentication-method=normal \
      --skip-test-db >"$DIR/log/mariadb-install.log" 2>&1 \
      || die "mariadb-install-db failed; see $DIR/log/mariadb-install.log"
  fi
  nohup mariadbd --no-defaults --user=root --datadir="$DIR/mysql" --bind-address=127.0.0.1 \
    --port="$MARIADB_PORT" --socket="$DIR/run/mariadb.sock" --pid-file="$DIR/run/mariadb.pid" \
    --log-error="$DIR/log/mariadb.log" --innodb-buffer-pool-size=64M >/dev/null 2>&1 &
  wait_for 60 mysql_cmd -e "select 1" || die "MariaDB did not answer on port $MARIADB_PORT; see $DIR/log/mariadb.log"
  mysql_cmd <<EOF
CREATE DATABASE IF NOT EXISTS slurm_acct_db;
CREATE USER IF NOT EXISTS 'slurm'@'localhost' IDENTIFIED BY 'slurm';
CREATE USER IF NOT EXISTS 'slurm'@'127.0.0.1' IDENTIFIED BY 'slurm';
GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';
GRANT ALL ON slurm_acct_db.* TO 'slurm'@'127.0.0.1';
FLUSH PRIVILEGES;
EOF
  log "MariaDB started (pid $(alive mariadb), port $MARIADB_PORT)"
}

start_slurmdbd() {
  if ! alive slurmdbd >/dev/null; then
    slurmdbd || die "slurmdbd did not start; see $DIR/log/slurmdbd.log"
    wait_for 30 sacctmgr -n list cluster || die "slurmdbd does not answer; see $DIR/log/slurmdbd.log"
    log "slurmdbd started (pid $(alive slurmdbd))"
  fi
  if [[ -z $(sacctmgr -n -P list cluster "$CLUSTER" format=cluster) ]]; then
    sacctmgr -i add cluster "$CLUSTER" >/dev/null || die "sacctmgr add cluster $CLUSTER failed"
  fi
}

node_state() { sinfo -h -n "$HOST" -o %T 2>/dev/null | head -1; }
node_ready() { [[ $(node_state) =~ ^(idle|mixed|allocated|completing)$ ]]; }

start_slurm() {
  if ! alive slurmctld >/dev/null; then
    slurmctld || die "slurmctld did not start; see $DIR/log/slurmctld.log"
    wait_for 30 scontrol ping || die "slurmctld does not answer; see $DIR/log/slurmctld.log"
    log "slurmctld started (pid $(alive slurmctld))"
  elif ((CONF_CHANGED)); then
    scontrol reconfigure >/dev/null || die "scontrol reconfigure failed; see $DIR/log/slurmctld.log"
    log "slurmctld reread $DIR/etc/slurm.conf"
  fi
  if ! alive slurmd >/dev/null; then
    slurmd || die "slurmd did not start; see $DIR/log/slurmd.log"
    wait_for 10 alive slurmd || die "slurmd exited; see $DIR/log/slurmd.log"
    log "slurmd started (pid $(alive slurmd))"
  fi
  if [[ $(node_state) =~ (drain|down) ]]; then
    scontrol update nodename="$HOST" state=resume >/dev/null 2>&1 || true
  fi
  wait_for 60 node_ready || die "node $HOST is '$(node_state)', not idle; see $DIR/log/slurmd.log and $DIR/log/slurmctld.log"
}

up() {
  [[ $(id -u) == 0 ]] || die "needs root (the daemons run as root and munge as user munge)"
  mkdir -p "$DIR"/{etc,run,log,spool,state}
  install_packages
  write_configs
  link_client_config
  start_munge
  start_mariadb
  start_slurmdbd
  start_slurm
  log "up: node $HOST $(node_state); configs, pids and logs in $DIR"
}

stop_daemon() {
  local name=$1 pid
  pid=$(alive "$name") || return 0
  kill "$pid" 2>/dev/null || true
  for _ in $(seq 1 60); do kill -0 "$pid" 2>/dev/null || break; sleep 0.5; done
  if kill -0 "$pid" 2>/dev/null; then kill -KILL "$pid" 2>/dev/null || true; fi
  rm -f "$DIR/run/$name.pid"
  log "$name stopped (pid $pid)"
}

down() {
  if alive slurmctld >/dev/null; then
    scancel --full --cluster="$CLUSTER" --state=PENDING,RUNNING,SUSPENDED -u root >/dev/null 2>&1 || true
    local ids
    ids=$(squeue -h -o %i 2>/dev/null || true)
    [[ -n $ids ]] && scancel $ids >/dev/null 2>&1 || true
    wait_for 45 test -z "$(squeue -h -o %i 2>/dev/null)" || log "jobs still in the queue: $(squeue -h -o %i | tr '\n' ' ')"
  fi
  stop_daemon slurmd
  stop_daemon slurmctld
  stop_daemon slurmdbd
  stop_daemon mariadb
  stop_daemon munged  # only a munged this script started has its pid file here
  if [[ -L /etc/slurm/slurm.conf && $(readlink /etc/slurm/slurm.conf) == "$DIR/etc/slurm.conf" ]]; then
    rm -f /etc/slurm/slurm.conf
  fi
  log "down (state and logs kept in $DIR)"
}

status() {
  local name pid rc=0
  if pid=$(alive munged); then echo "munged: running (pid $pid)"
  elif munge_works; then echo "munged: running (not started by this script)"
  else echo "munged: not running"; rc=3; fi
  for name in mariadb slurmdbd slurmctld slurmd; do
    if pid=$(alive "$name"); then echo "$name: running (pid $pid)"; else echo "$name: not running"; rc=3; fi
  done
  if [[ $rc == 0 ]]; then
    echo "node $HOST: $(node_state)"
    squeue -o "%.12i %.9P %.20j %.8T %.10M %R" 2>/dev/null || true
  fi
  echo "directory: $DIR"
  return $rc
}

case ${1:-} in
  up) up ;;
  down) down ;;
  status) status ;;
  env) echo "export SLURM_CONF=$DIR/etc/slurm.conf" ;;
  *) echo "usage: $0 up|down|status|env   (directory: \${LOCAL_SLURM_DIR:-/tmp/qdrl-slurm})" >&2; exit 2 ;;
esac
