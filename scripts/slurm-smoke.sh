#!/usr/bin/env bash
# Smoke test of the Slurm path of piezo-sweep on one machine: brings up a throw-away single-node
# Slurm (munged + slurmctld + slurmd, no systemd, no cgroups), submits scripts/sweep-slurm.sbatch as
# a 4-task job array plus a dependent merge job, runs the same sweep unsharded, and checks that the
# merged folder is byte for byte the unsharded one. Everything it starts is stopped again and its
# scratch folder removed, whatever happens.
#
# Usage (as root, from anywhere):  scripts/slurm-smoke.sh
# Exit codes: 0 pass, 1 fail, 77 Slurm cannot run on this machine (reason printed).
# Environment: SLURM_SMOKE_TIMEOUT (seconds to wait for the jobs, default 300),
#              SLURM_SMOKE_KEEP=1 (keep the scratch folder for inspection; daemons are still stopped).
# Needs Debian 12 (Slurm 22.05); installs slurm-wlm and munge if they are missing.
set -euo pipefail

repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$repo"
bin=build/bin/piezo-sweep
job_timeout=${SLURM_SMOKE_TIMEOUT:-300}
tasks=4
# The sweep; paths are relative to the repository root, where the jobs and the unsharded run start.
sweep=(montecarlo configs/default.json --samples 400 --seed 3
       --dist 'm=normal(0.8kg,5%)' --dist 'k=uniform(80N/um,100N/um)')

say() { echo "slurm-smoke: $*"; }
show_logs() {
  [ -n "${scratch:-}" ] && [ -d "$scratch/log" ] || return 0 # nothing started yet
  local f
  for f in "$scratch"/log/* "$scratch"/munge/munged.log; do
    [ -s "$f" ] || continue
    echo "----- ${f#"$scratch"/} (last 40 lines) -----" >&2
    tail -n 40 "$f" >&2
  done
}
fail() { echo "slurm-smoke: FAIL: $*" >&2; show_logs; exit 1; }
# The machine (a container or sandbox, say) cannot run the Slurm or MUNGE daemons: not a failure of
# the project. The daemons' logs follow the message.
unsupported() { echo "slurm-smoke: SKIP (77): Slurm cannot run on this machine: $*" >&2; show_logs; exit 77; }

[ "$(id -u)" -eq 0 ] || { echo "slurm-smoke: must run as root (installs packages, starts daemons)" >&2; exit 1; }

# --- packages -------------------------------------------------------------------------------------
installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q 'install ok installed'; }
missing=()
for p in slurm-wlm munge; do installed "$p" || missing+=("$p"); done
if [ ${#missing[@]} -gt 0 ]; then
  say "installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  # The packages try to start their services; without a slurm.conf in /etc/slurm those fail or are
  # refused, which is fine: this script starts its own daemons below.
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
for c in munged munge slurmctld slurmd sbatch squeue sinfo scontrol scancel; do
  command -v "$c" >/dev/null || fail "$c not found after installing slurm-wlm and munge"
done

# --- project binary -------------------------------------------------------------------------------
if [ ! -x "$bin" ]; then
  say "$bin missing, building with scripts/build.sh"
  scripts/build.sh
fi

# --- scratch folder and teardown ------------------------------------------------------------------
scratch=$(mktemp -d -t piezo-slurm-smoke.XXXXXX)
# munged insists that every directory above its socket is searchable by everybody.
chmod 755 "$scratch"
mkdir -p "$scratch"/{etc,state,spool,run,log,out,munge}
conf=$scratch/etc/slurm.conf
export SLURM_CONF=$conf # every client command (sbatch, squeue, sinfo, ...) and the jobs use it
munged_pid='' ctld_pid='' slurmd_pid='' jobs=()


stop_pid() { # stop_pid <pid> <name>: TERM, wait up to 10 s, then KILL
  local pid=$1 i
  [ -n "$pid" ] && kill -0 "$pid" 2>/dev/null || return 0
  kill "$pid" 2>/dev/null || true
  for i in $(seq 50); do kill -0 "$pid" 2>/dev/null || return 0; sleep 0.2; done
  echo "slurm-smoke: $2 (pid $pid) ignored SIGTERM, killing it" >&2
  kill -9 "$pid" 2>/dev/null || true
}

teardown() {
  local rc=$? i
  trap - EXIT INT TERM
  set +e
  if [ ${#jobs[@]} -gt 0 ] && [ -n "$ctld_pid" ] && kill -0 "$ctld_pid" 2>/dev/null; then
    scancel "${jobs[@]}" 2>/dev/null
    # Give slurmd time to end the job steps before it goes away itself.
    for i in $(seq 50); do [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.2; done
  fi
  stop_pid "$slurmd_pid" slurmd
  stop_pid "$ctld_pid" slurmctld
  stop_pid "$munged_pid" munged
  if [ "${SLURM_SMOKE_KEEP:-0}" = 1 ]; then
    echo "slurm-smoke: kept $scratch" >&2
  else
    rm -rf "$scratch"
  fi
  exit "$rc"
}
trap teardown EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# --- munge ----------------------------------------------------------------------------------------
# Slurm authenticates every message with MUNGE. The key is the machine's (created once if there is
# none, as the munge package would); the daemon is our own, on a socket in the scratch folder, so a
# munged the machine already runs is left alone.
key=/etc/munge/munge.key
if [ ! -s "$key" ]; then
  say "creating $key"
  install -d -o munge -g munge -m 700 /etc/munge
  mungekey --create --keyfile="$key"
  chown munge:munge "$key"
  chmod 400 "$key"
fi
chown munge:munge "$scratch/munge"
runuser -u munge -- munged --key-file="$key" --socket="$scratch/munge/munge.socket" \
  --pid-file="$scratch/munge/munged.pid" --log-file="$scratch/munge/munged.log" \
  --seed-file="$scratch/munge/munged.seed" ||
  unsupported "munged did not start"
munged_pid=$(cat "$scratch/munge/munged.pid")
munge -n -S "$scratch/munge/munge.socket" | unmunge -S "$scratch/munge/munge.socket" >/dev/null ||
  unsupported "munged started but cannot encode and decode a credential"

# --- slurm.conf -----------------------------------------------------------------------------------
host=$(hostname -s)
cpus=$(nproc)
# RealMemory must not exceed what slurmd finds, or the node is drained ("Low RealMemory"): 90% of
# the total that free -m reports.
mem=$(free -m | awk '/^Mem:/ { printf "%d", $2 * 0.9 }')
# Ports: the defaults unless something (another Slurm, a stale run) listens there already.
free_port() {
  local p=$1
  while ss -Hltn "sport = :$p" 2>/dev/null | grep -q .; do p=$((p + 1)); done
  echo "$p"
}
ctld_port=$(free_port 6817)
slurmd_port=$(free_port $((ctld_port + 1)))

cat >"$conf" <<EOF
# Throw-away single-node Slurm written by scripts/slurm-smoke.sh; removed when the script ends.
ClusterName=piezo-smoke
# Controller and the one compute node are this machine, reached over loopback so that the test does
# not depend on how the host name resolves.
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
# Daemons and jobs run as root: no slurm user to create, and root owns the scratch folder.
SlurmUser=root
SlurmdUser=root
# MUNGE authentication through the munged this script started.
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$scratch/munge/munge.socket
# All state, spool, pid and log files live in the scratch folder.
StateSaveLocation=$scratch/state
SlurmdSpoolDir=$scratch/spool
SlurmctldPidFile=$scratch/run/slurmctld.pid
SlurmdPidFile=$scratch/run/slurmd.pid
SlurmctldLogFile=$scratch/log/slurmctld.log
SlurmdLogFile=$scratch/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
# No cgroups (containers and sandboxes often have none that can be written): track job processes
# through /proc, bind no tasks to CPUs, gather no accounting data.
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
# No slurmdbd and no job completion log.
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
# Schedule cores, not memory: jobs ask for no memory, and with CR_Core_Memory each would get the
# whole node, so the array tasks would queue behind one another for no reason.
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
SwitchType=switch/none
# A node that was down comes back as soon as its slurmd registers.
ReturnToService=2
# Trust CPUs/RealMemory below instead of draining the node when slurmd's own hardware count
# (sockets, cores, threads) differs from them.
SlurmdParameters=config_overrides
# If an array task fails the merge (afterok) can never start: cancel it instead of leaving it
# pending forever.
DependencyParameters=kill_invalid_depend
# No mail is sent; without this slurmctld logs an error when mail(1) is not installed.
MailProg=/bin/true
NodeName=$host NodeAddr=127.0.0.1 NodeHostname=$host CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

# --- daemons --------------------------------------------------------------------------------------
wait_for() { # wait_for <seconds> <command...>: poll every 0.5 s until the command succeeds
  local n=$(($1 * 2)); shift
  while [ "$n" -gt 0 ]; do "$@" && return 0; sleep 0.5; n=$((n - 1)); done
  return 1
}
pid_alive() { [ -s "$1" ] && kill -0 "$(cat "$1")" 2>/dev/null; }

say "starting slurmctld and slurmd on $host ($cpus CPUs, ${mem} MB, ports $ctld_port/$slurmd_port)"
# -c: start from empty state (the state folder is new anyway); daemonizes and writes its pid file.
slurmctld -c -f "$conf" || unsupported "slurmctld exited with status $? at start"
wait_for 10 pid_alive "$scratch/run/slurmctld.pid" || unsupported "slurmctld did not stay up"
ctld_pid=$(cat "$scratch/run/slurmctld.pid")
ctld_up() { scontrol ping 2>/dev/null | grep -q UP; }
wait_for 30 ctld_up || unsupported "slurmctld does not answer scontrol ping"
slurmd -f "$conf" || unsupported "slurmd exited with status $? at start"
wait_for 10 pid_alive "$scratch/run/slurmd.pid" || unsupported "slurmd did not stay up"
slurmd_pid=$(cat "$scratch/run/slurmd.pid")
node_idle() { [ "$(sinfo -h -n "$host" -o %T 2>/dev/null)" = idle ]; }
wait_for 60 node_idle ||
  unsupported "node $host not idle after 60 s (state: $(sinfo -h -n "$host" -o '%T %E' 2>&1))"
say "node $host is idle"

# --- jobs -----------------------------------------------------------------------------------------
# The array script asks for 2 CPUs per task; a 1-CPU machine can only give one.
cpt=$((cpus < 2 ? cpus : 2))
jid=$(sbatch --parsable --array=1-$tasks --cpus-per-task=$cpt --chdir="$repo" \
        --output="$scratch/log/sweep-%A_%a.out" --export=ALL,OUT="$scratch/out" \
        scripts/sweep-slurm.sbatch "${sweep[@]}") || fail "sbatch of the array failed"
jid=${jid%%;*}
jobs+=("$jid")
shards=$(for i in $(seq $tasks); do printf '%q ' "$scratch/out/shard-$i"; done)
mid=$(sbatch --parsable --dependency=afterok:"$jid" --job-name=piezo-merge --chdir="$repo" \
        --output="$scratch/log/merge-%j.out" \
        --wrap "$bin merge $shards--out $(printf '%q' "$scratch/out/merged")") ||
  fail "sbatch of the merge job failed"
mid=${mid%%;*}
jobs+=("$mid")
say "submitted array $jid (tasks 1-$tasks) and merge $mid (afterok:$jid)"

# Poll until neither job is pending or running, at most $job_timeout seconds.
# A squeue that fails (controller busy) counts as "still there".
jobs_left() { local q; q=$(squeue -h -j "$jid,$mid" -o %i 2>/dev/null) || return 0; [ -n "$q" ]; }
deadline=$((SECONDS + job_timeout))
while jobs_left; do
  if [ $SECONDS -ge $deadline ]; then
    squeue -j "$jid,$mid" >&2 || true
    fail "jobs still queued or running after $job_timeout s"
  fi
  sleep 1
done
# Finished jobs stay known to slurmctld for MinJobAge (300 s): every record must be COMPLETED.
job_states() { # one line per job record: <id> <state> <exit code>
  scontrol -o show job "$1" 2>/dev/null | awk '{
    delete f
    for (i = 1; i <= NF; i++) { n = index($i, "="); if (n) f[substr($i, 1, n - 1)] = substr($i, n + 1) }
    id = ("ArrayTaskId" in f) ? f["ArrayJobId"] "_" f["ArrayTaskId"] : f["JobId"]
    print id, f["JobState"], "exit=" f["ExitCode"]
  }'
}
states=$(job_states "$jid" | sort -V; job_states "$mid")
while read -r line; do say "  job $line"; done <<<"$states"
[ "$(echo "$states" | grep -c ' COMPLETED exit=0:0$')" -eq $((tasks + 1)) ] ||
  fail "not every job completed (expected $tasks array tasks and the merge job COMPLETED)"

# --- compare with one unsharded run ---------------------------------------------------------------
say "running the same sweep unsharded"
"$bin" "${sweep[@]}" --out "$scratch/out/whole" >"$scratch/log/whole.out" 2>&1 || fail "unsharded run failed"
for f in results.csv results.json summary.txt run.json; do
  cmp "$scratch/out/whole/$f" "$scratch/out/merged/$f" || fail "$f differs between merged and unsharded"
done
rows=$(($(wc -l <"$scratch/out/merged/results.csv") - 1))
say "PASS: Slurm array of $tasks tasks + afterok merge = unsharded run ($rows rows;" \
    "results.csv results.json summary.txt run.json identical)"
