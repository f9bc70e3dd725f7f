# Used by plain `snakemake` (Snakemake looks for profiles/default): two local cores.
cores: 2
printshellcmds: true
rerun-incomplete: true
