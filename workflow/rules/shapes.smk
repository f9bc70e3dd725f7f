# Initial shapes: one exact signed distance per case, then a table and a figure of all cases.


rule initial_shape:
    output:
        "results/cases/{case}/init.nc",
    params:
        case=case_params,
    log:
        "results/logs/initial_shape/{case}.log",
    benchmark:
        "results/benchmarks/initial_shape/{case}.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/initial_shape.py"


rule shapes_table:
    input:
        init_files(),
    output:
        "results/shapes.nc",
    log:
        "results/logs/shapes_table.log",
    benchmark:
        "results/benchmarks/shapes_table.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/shapes_table.py"


rule initial_shapes_figure:
    input:
        "results/shapes.nc",
    output:
        report(
            "results/figures/initial_shapes.png",
            caption="../report/initial_shapes.rst",
            category="Initial shapes",
        ),
    log:
        "results/logs/initial_shapes_figure.log",
    benchmark:
        "results/benchmarks/initial_shapes_figure.tsv"
    conda:
        "../envs/vesiflow.yaml"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/initial_shapes_figure.py"
