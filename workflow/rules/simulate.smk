# Relaxation runs: one solver run per case, then a per-case summary.


# Compile (and cache) the Numba kernels once before the cases fan out: on a fresh machine the
# first jobs would otherwise compile them all at once. A temp flag, so that each invocation that
# has cases to run warms up first (a second or two once the cache holds the kernels); ancient()
# keeps its new time stamp from making finished cases look out of date.
rule compile_kernels:
    output:
        temp("results/logs/compile_kernels.done"),
    params:
        model=model_params,
    log:
        "results/logs/compile_kernels.log",
    benchmark:
        "results/benchmarks/compile_kernels.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    script:
        "../scripts/compile_kernels.py"


rule simulate:
    input:
        "results/cases/{case}/init.nc",
        kernels=ancient("results/logs/compile_kernels.done"),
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
