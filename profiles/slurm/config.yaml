# Cluster profile: `snakemake --workflow-profile profiles/slurm`
# Needs `pip install snakemake-executor-plugin-slurm`. Each solver job asks for the threads and
# memory its rule declares; set your account/partition below or with --default-resources.
executor: slurm
jobs: 50
latency-wait: 60
rerun-incomplete: true
retries: 1
default-resources:
  slurm_partition: "compute"
  slurm_account: ""
  mem_mb: 4000
  runtime: 240
set-threads:
  simulate: 4
# Sites without SLURM accounting (no sacct database): recent versions of the plugin can query
# job states with squeue instead; uncomment (option `--slurm-status-command` on the command line):
# slurm-status-command: squeue
