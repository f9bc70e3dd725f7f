#!/usr/bin/env bash
# Run the .test sweep through profiles/slurm on a single-node SLURM set up on this machine.
#
#   sudo PYTHON=.venv/bin/python bash .ci/slurm/run-local-slurm.sh     (from the repository root)
#
# Needs root on a Debian machine (bookworm: SLURM 22.05) with network access to Debian's
# packages and PyPI. It
#   1. installs munge, slurmctld, slurmd and slurm-client from Debian's packages (apt-get);
#   2. writes a single-node /etc/slurm/slurm.conf (no accounting database: accounting_storage/none,
#      job completions to a text file) with this machine's CPUs and memory (`slurmd -C`),
#      starts munged, slurmctld and slurmd;
#   3. installs snakemake-executor-plugin-slurm (version pinned in constraints.txt) into $PYTHON's
#      environment;
#   4. runs the .test/config.yaml sweep through `--workflow-profile profiles/slurm` in a temporary
#      directory, and the same sweep locally in another;
#   5. checks that every job Snakemake ran was submitted with sbatch (the SLURM job ids in
#      Snakemake's log against slurmctld's job-completion record, all COMPLETED, one per job)
#      and that both sweep.nc files hold the same data (provenance attributes aside);
#   6. stops the daemons (also on failure). Installed packages and /etc/slurm stay.
# Not part of the default tests (it needs root and a package install). Exit status 0 = all checks
# passed. KEEP=1 keeps the temporary directory; SLURM_WORKDIR=<dir> chooses it (and is kept);
# REUSE_LOCAL=1 with SLURM_WORKDIR of an earlier run skips the local run when its sweep.nc is there.
set -euo pipefail
cd "$(dirname "$0")/../.."
repo=$(pwd)
PYTHON=${PYTHON:-python3}
PYTHON=$(command -v "$PYTHON")

say() { printf '[slurm-check %s] %s\n' "$(date -u +%H:%M:%S)" "$*"; }
die() { say "FAILED: $*" >&2; exit 1; }

[ "$(id -u)" -eq 0 ] || die "run as root (installs packages and starts daemons)"
command -v apt-get >/dev/null || die "needs a Debian machine (apt-get)"
t_start=$(date +%s)

# -------------------------------------------------------------------------- 1. packages
say "installing munge, slurmctld, slurmd, slurm-client from Debian"
apt-get update -q >/dev/null
DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
    munge slurmctld slurmd slurm-client >/dev/null
say "$(slurmctld -V) / $(munged --version 2>&1 | head -1)"

# -------------------------------------------------------------------------- 2. configuration, daemons
work=${SLURM_WORKDIR:-$(mktemp -d /tmp/vesiflow-slurm.XXXXXX)}
mkdir -p "$work"
chmod 755 "$work"
spool=/var/spool/vesiflow-slurm
logs=/var/log/vesiflow-slurm
mkdir -p "$spool/ctld" "$spool/d" "$logs" /run/munge /etc/slurm
chown slurm: "$spool/ctld" "$logs"
: > "$logs/jobcomp.txt"; chown slurm: "$logs/jobcomp.txt"

stop_daemons() {
    for pidfile in /run/vesiflow-slurmd.pid /run/vesiflow-slurmctld.pid /run/munge/vesiflow-munged.pid; do
        if [ -s "$pidfile" ]; then
            kill "$(cat "$pidfile")" 2>/dev/null || true
        fi
    done
    sleep 2
    say "daemons stopped"
    if [ "${KEEP:-0}" != 1 ] && [ -z "${SLURM_WORKDIR:-}" ]; then rm -rf "$work"; else say "kept $work"; fi
}
trap stop_daemons EXIT

[ -s /etc/munge/munge.key ] || { mungekey --create --force 2>/dev/null || dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none; }
chown munge: /etc/munge/munge.key /run/munge; chmod 400 /etc/munge/munge.key
runuser -u munge -- /usr/sbin/munged --pid-file=/run/munge/vesiflow-munged.pid --force
munge -n | unmunge >/dev/null || die "munge does not work"

host=$(hostname -s)
node=$(slurmd -C | head -1)     # NodeName=<host> CPUs=... RealMemory=... of this machine
cpus=$(sed -n 's/.* CPUs=\([0-9]*\).*/\1/p' <<<"$node")
cat > /etc/slurm/slurm.conf <<EOF
# Single-node SLURM written by .ci/slurm/run-local-slurm.sh (vesiflow); no accounting database.
ClusterName=vesiflow-local
SlurmctldHost=$host(127.0.0.1)
SlurmUser=slurm
AuthType=auth/munge
StateSaveLocation=$spool/ctld
SlurmdSpoolDir=$spool/d
SlurmctldPidFile=/run/vesiflow-slurmctld.pid
SlurmdPidFile=/run/vesiflow-slurmd.pid
SlurmctldLogFile=$logs/slurmctld.log
SlurmdLogFile=$logs/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
MinJobAge=600
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=$logs/jobcomp.txt
$node NodeAddr=127.0.0.1 State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
say "node: $node"
slurmctld
slurmd
for _ in $(seq 60); do
    state=$(sinfo -h -n "$host" -o %T 2>/dev/null || true)
    [ "$state" = idle ] && break
    sleep 1
done
[ "$state" = idle ] || { tail -20 "$logs/slurmctld.log" "$logs/slurmd.log" >&2; die "node $host is '$state', not idle"; }
say "SLURM up: $(sinfo -h -o '%P %a %D %T %c cpus %m MB')"
if sacct -X -n >/dev/null 2>&1; then say "sacct works here"; else say "sacct fails here: $(sacct -X -n 2>&1 | head -1)"; fi

# -------------------------------------------------------------------------- 3. the executor plugin
say "installing snakemake-executor-plugin-slurm into $("$PYTHON" -c 'import sys; print(sys.prefix)')"
"$PYTHON" -m pip install -q -c constraints.txt snakemake-executor-plugin-slurm
say "$("$PYTHON" -m pip list 2>/dev/null | grep -Ei '^(snakemake|snakemake-executor-plugin-slurm) ' | tr -s ' ' | paste -sd ' ')"

# -------------------------------------------------------------------------- 4. the two runs
# Same FFTW plans in both runs (FFTW_MEASURE may pick another algorithm each time: rounding-level
# differences), and no more threads per solver job than the node has CPUs.
export VESIFLOW_FFTW_WISDOM="$work/fftw-wisdom.txt"
threads=()
if [ "$cpus" -lt 4 ]; then threads=(--set-threads "simulate=$cpus"); fi
if [ "${REUSE_LOCAL:-0}" = 1 ] && [ -s "$work/local/results/sweep.nc" ]; then
    say "reusing the local run in $work/local"
else
    say "local run (${threads[*]:-profile threads})"
    rm -rf "$work/local"
    t0=$(date +%s)
    "$PYTHON" -m snakemake --cores "$cpus" --configfile "$repo/.test/config.yaml" --directory "$work/local" \
        "${threads[@]}" > "$work/local.log" 2>&1 || { tail -30 "$work/local.log" >&2; die "local run failed"; }
    say "local run done in $(( $(date +%s) - t0 )) s"
fi
rm -rf "$work/slurm"

say "SLURM run: snakemake --workflow-profile profiles/slurm --configfile .test/config.yaml ${threads[*]}"
t0=$(date +%s)
"$PYTHON" -m snakemake --workflow-profile "$repo/profiles/slurm" --configfile "$repo/.test/config.yaml" \
    --directory "$work/slurm" "${threads[@]}" > "$work/slurm.log" 2>&1 \
    || { tail -40 "$work/slurm.log" >&2; tail -20 "$logs/slurmctld.log" >&2; die "SLURM run failed"; }
say "SLURM run done in $(( $(date +%s) - t0 )) s"

# -------------------------------------------------------------------------- 5. checks
"$PYTHON" - "$work" "$logs/jobcomp.txt" <<'EOF'
import re, sys
from pathlib import Path
import xarray as xr

work, jobcomp = Path(sys.argv[1]), Path(sys.argv[2])
log = (work / "slurm.log").read_text()
submitted = re.findall(r"Job (\d+) has been submitted with SLURM jobid (\d+) \(log: .*?/rule_(\w+?)/", log)
done = re.search(r"(\d+) of (\d+) steps \(100%\) done", log)
assert done and done.group(1) == done.group(2), "Snakemake did not finish every step"
n_steps = int(done.group(2))
local_rules = len(re.findall(r"^localrule \w+:", log, flags=re.M))
records = {m["JobId"]: m for m in (dict(kv.split("=", 1) for kv in line.split() if "=" in kv)
                                   for line in jobcomp.read_text().splitlines())}
ids = [sid for _, sid, _ in submitted]
rule_of = {sid: rule for _, sid, rule in submitted}
problems = []
if len(set(ids)) != len(ids):
    problems.append(f"a SLURM job id repeats: {ids}")
if len(ids) + local_rules != n_steps:
    problems.append(f"{n_steps} steps but {len(ids)} sbatch submissions and {local_rules} local rules")
for sid in ids:
    rec = records.get(sid)
    if rec is None:
        problems.append(f"SLURM job {sid} is not in slurmctld's job-completion record")
    elif rec.get("JobState") != "COMPLETED":
        problems.append(f"SLURM job {sid} ended {rec.get('JobState')}")
print(f"[slurm-check] {n_steps} steps: {len(ids)} submitted with sbatch (SLURM job ids "
      f"{min(map(int, ids))}..{max(map(int, ids))}), {local_rules} local rule(s) (all); slurmctld recorded "
      f"{sum(records.get(s, {}).get('JobState') == 'COMPLETED' for s in ids)} of them COMPLETED")
for rule in dict.fromkeys(rule_of.values()):
    jobs = [records.get(s, {}) for s in ids if rule_of[s] == rule]
    print(f"[slurm-check]   {rule}: {len(jobs)} job(s), "
          f"{'/'.join(sorted({j.get('JobState', '?') for j in jobs}))}, cpus {sorted({j.get('ProcCnt') for j in jobs})}, "
          f"{sorted({j.get('Tres', '').split(',')[1] if ',' in j.get('Tres', '') else '?' for j in jobs})}, "
          f"partition {sorted({j.get('Partition') for j in jobs})}")

PROVENANCE = {"created", "git_commit", "history", "host"}  # differ between any two runs


def provenance(name):
    """Attributes and variables that record when, where or how long, not what was computed."""
    return name in PROVENANCE or name.startswith("compute_time")  # reference.nc: seconds per branch


def strip(ds):
    ds = ds.drop_vars([v for v in ds.variables if provenance(v)])
    ds.attrs = {k: v for k, v in ds.attrs.items() if not provenance(k)}
    for var in ds.variables.values():
        var.attrs = {k: v for k, v in var.attrs.items() if not provenance(k)}
    return ds


compared = 0
for local in sorted((work / "local" / "results").rglob("*.nc")):
    rel = local.relative_to(work / "local")
    other = work / "slurm" / rel
    if not other.exists():
        problems.append(f"{rel} missing from the SLURM run")
        continue
    with xr.open_dataset(local) as a, xr.open_dataset(other) as b:
        try:
            xr.testing.assert_identical(strip(a.load()), strip(b.load()))
        except AssertionError as err:
            problems.append(f"{rel} differs between the local and the SLURM run:\n{err}")
    compared += 1
print(f"[slurm-check] {compared} netCDF outputs compared (sweep.nc among them): "
      + ("identical apart from provenance (created, git_commit, compute_time*)"
         if not any("differs" in p for p in problems) else "DIFFER"))
if problems:
    print("[slurm-check] FAILED:\n  " + "\n  ".join(problems), file=sys.stderr)
    sys.exit(1)
EOF
say "all checks passed in $(( $(date +%s) - t_start )) s in all; job log excerpt:"
grep -m3 "submitted with SLURM jobid" "$work/slurm.log" | sed 's/^/    /'
tail -3 "$logs/jobcomp.txt" | cut -c1-200 | sed 's/^/    /'
