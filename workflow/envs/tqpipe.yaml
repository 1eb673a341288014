# Conda environment for --use-conda runs; the project itself is installed from this repository.
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -e ../..
