# The sweep dataset and its figures.


rule sweep:
    input:
        summary_files(),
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
            caption="../report/{figure}.rst",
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
