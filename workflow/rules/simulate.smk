# Relaxation runs: one solver run per case, then a per-case summary.


rule simulate:
    input:
        "results/cases/{case}/init.nc",
    output:
        "results/cases/{case}/run.nc",
    params:
        model=model_params,
    log:
        "results/logs/simulate/{case}.log",
    benchmark:
        "results/benchmarks/simulate/{case}.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=240,
    script:
        "../scripts/simulate.py"


rule case_summary:
    input:
        "results/cases/{case}/run.nc",
    output:
        "results/cases/{case}/summary.nc",
    log:
        "results/logs/case_summary/{case}.log",
    benchmark:
        "results/benchmarks/case_summary/{case}.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/case_summary.py"


rule case_figure:
    input:
        "results/cases/{case}/run.nc",
    output:
        "results/figures/cases/{case}.png",
    log:
        "results/logs/case_figure/{case}.log",
    benchmark:
        "results/benchmarks/case_figure/{case}.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/case_figure.py"
