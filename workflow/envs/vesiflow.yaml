# Software of every rule: vesiflow and its dependencies (pyproject.toml), for `snakemake --use-conda`.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
