# Cluster profile: `snakemake --workflow-profile profiles/slurm`
# Needs `pip install -c constraints.txt snakemake-executor-plugin-slurm` (tested with 2.8.0 on
# SLURM 22.05: .ci/slurm/run-local-slurm.sh). Each job asks for the threads, memory and runtime
# its rule declares, in the cluster's default partition, under the user's default account.
executor: slurm
jobs: 50
latency-wait: 60
rerun-incomplete: true
retries: 1
default-resources:
  mem_mb: 4000
  runtime: 240
  # Where the cluster needs them (per rule: --set-resources simulate:slurm_partition=long);
  # without an account the plugin warns "No SLURM account given, trying to guess" and submits
  # without -A, i.e. under the user's default account:
  # slurm_partition: "compute"
  # slurm_account: "my-project"
set-threads:
  simulate: 4
# Job states from squeue, not sacct: works on clusters without an accounting database (where
# sacct exists but fails, and the plugin's default would poll it for ever) as long as finished
# jobs stay in squeue for MinJobAge >= 120 s (SLURM's default is 300 s); where MinJobAge is
# shorter and sacct exists, the plugin falls back to sacct by itself.
slurm-status-command: squeue
