# A throw-away single-node Slurm cluster on localhost, for tests/slurm/run.sh (sourced).
# Everything lives under $SLURM_TEST_DIR; nothing in /etc is touched: the daemons and the
# client commands find the configuration through SLURM_CONF and munge through its socket.
# Defines slurm_cluster_start, slurm_cluster_stop and slurm_cluster_report (what the daemons
# said, for the caller's failure report); needs root (slurmd runs jobs as root here). Nothing depends on name resolution: a bare root (debootstrap minbase)
# has no /etc/hosts, so neither the machine's name nor "localhost" resolves there. munged gets
# its origin address, slurmd its node name, the configuration every address.

slurm_cluster_install() {
  local missing=()
  for p in munge slurmctld slurmd slurm-client; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "slurm test: installing ${missing[*]}"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
  fi
}

slurm_cluster_start() {
  local t="$SLURM_TEST_DIR"
  mkdir -p "$t/munge" "$t/state" "$t/spool" "$t/log"
  chmod 700 "$t/munge"
  # munged refuses a key that others can read, and wants its own directories private.
  dd if=/dev/urandom of="$t/munge/munge.key" bs=1024 count=1 status=none
  chmod 400 "$t/munge/munge.key"
  # --origin: else munged looks up the machine's name (the warning 'Failed to lookup origin').
  munged --force --origin=127.0.0.1 --key-file="$t/munge/munge.key" \
    --socket="$t/munge/munge.socket" --pid-file="$t/munge/munged.pid" \
    --log-file="$t/munge/munged.log" --seed-file="$t/munge/munged.seed" \
    >"$t/log/munged.out" 2>&1 || { slurm_cluster_failed "munged did not start"; return 1; }
  local cpus; cpus=$(nproc)
  # Two free ports in a row, away from the defaults: neither a real Slurm on the machine nor
  # another run of this test is disturbed.
  local port="${SLURM_TEST_PORT:-$(python3 - <<'PY'
import random, socket
for _ in range(200):
    p = random.randrange(20000, 60000, 2)
    try:
        for q in (p, p + 1):
            s = socket.socket(); s.bind(("127.0.0.1", q)); s.close()
        print(p); break
    except OSError:
        pass
PY
)}"
  # Addresses are given, not looked up: a bare Debian (debootstrap minbase) has no /etc/hosts,
  # and there slurmd could not resolve "localhost" and never registered.
  cat > "$t/slurm.conf" <<CONF
ClusterName=spreadsense-test
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$t/munge/munge.socket
StateSaveLocation=$t/state
SlurmdSpoolDir=$t/spool
SlurmctldPidFile=$t/slurmctld.pid
SlurmdPidFile=$t/slurmd.pid
SlurmctldLogFile=$t/log/slurmctld.log
SlurmdLogFile=$t/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=sched_interval=2
MpiDefault=none
ReturnToService=2
MinJobAge=300
KillWait=5
InactiveLimit=0
SlurmctldTimeout=30
SlurmdTimeout=30
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=1000 State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$t/slurm.conf"
  # slurmd (22.05) sets up its cgroup plugin even with proctrack/linuxproc and task/none, and
  # stops without a cgroup file system: a chroot must have /sys mounted with its submounts.
  mountpoint -q /sys/fs/cgroup ||
    { slurm_cluster_failed "no cgroup file system at /sys/fs/cgroup, which slurmd needs"; return 1; }
  slurmctld -c -i >"$t/log/slurmctld.out" 2>&1 ||
    { slurm_cluster_failed "slurmctld did not start"; return 1; }
  # -N: slurmd would otherwise find its node by the machine's name, which is not in slurm.conf.
  slurmd -c -N localhost >"$t/log/slurmd.out" 2>&1 ||
    { slurm_cluster_failed "slurmd did not start"; return 1; }
  # Registration is an event with no notice: ask until the node says idle (it takes about a
  # second; the daemons' logs say why if it never does).
  local t0=$SECONDS
  while [ $((SECONDS - t0)) -lt 30 ]; do
    if timeout 5 sinfo --noheader --nodes=localhost --format=%t 2>/dev/null | grep -qx "idle"; then
      echo "slurm test: node localhost idle after $((SECONDS - t0)) s ($cpus CPUs, ports $port-$((port + 1)))"
      return 0
    fi
    sleep 0.5
  done
  slurm_cluster_failed "the node never became idle"
  return 1
}

slurm_cluster_failed() {  # MESSAGE
  echo "slurm test: $1 (the daemons' logs follow in the failure report)" >&2
}

# What the daemons said: the ends of their logs and of their start-up output, and the node's
# and the queue's state. For a failure's report (stderr).
slurm_cluster_report() {
  local t="$SLURM_TEST_DIR" f
  {
    echo "---- sinfo -N -l"
    timeout 10 sinfo -N -l 2>&1 || true
    echo "---- squeue"
    timeout 10 squeue --array 2>&1 || true
    for f in "$t/munge/munged.log" "$t/log/munged.out" "$t/log/slurmctld.log" \
      "$t/log/slurmctld.out" "$t/log/slurmd.log" "$t/log/slurmd.out"; do
      [ -s "$f" ] || continue
      echo "---- ${f#"$t"/} (last 30 lines)"
      tail -n 30 "$f"
    done
  } >&2
}

slurm_cluster_stop() {
  local t="$SLURM_TEST_DIR" f pid
  [ -n "${SLURM_CONF:-}" ] && timeout 10 scancel --quiet --user=root 2>/dev/null || true
  for f in "$t/slurmd.pid" "$t/slurmctld.pid" "$t/munge/munged.pid"; do
    [ -f "$f" ] || continue
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null || true
    for _ in $(seq 1 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
    kill -9 "$pid" 2>/dev/null || true
  done
}
