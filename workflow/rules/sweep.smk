# The sweep dataset and its figures.


rule reference_branches:
    output:
        "results/reference.nc",
    params:
        c0=config.get("model", {}).get("c0", 0.0),
        taus=config.get("reference", {}).get("taus", []),
        branches=config.get("reference", {}).get("branches", []),
    log:
        "results/logs/reference_branches.log",
    benchmark:
        "results/benchmarks/reference_branches.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    script:
        "../scripts/reference_branches.py"


rule sweep:
    input:
        summaries=summary_files(),
        reference="results/reference.nc",
    output:
        "results/sweep.nc",
    log:
        "results/logs/sweep.log",
    benchmark:
        "results/benchmarks/sweep.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    script:
        "../scripts/sweep.py"


rule figure:
    input:
        "results/sweep.nc",
    output:
        report(
            "results/figures/{figure}.png",
            caption="../report/sweep_figure.rst",
            category="Sweep",
        ),
    log:
        "results/logs/figure/{figure}.log",
    benchmark:
        "results/benchmarks/figure/{figure}.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=4000,
        runtime=10,
    script:
        "../scripts/figure.py"
