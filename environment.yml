# conda users: `conda env create -f environment.yml && conda activate multirotor`
# The package list must agree with pyproject.toml (tests/test_policy.py checks it).
name: multirotor
channels:
  - conda-forge
dependencies:
  - python>=3.10
  - pip
  - numpy>=1.26
  - scipy>=1.11
  - sympy>=1.12
  - matplotlib>=3.8
  - pillow>=10
  - ipywidgets>=8.1
  - jupyterlab>=4.0
  - control>=0.10
  - numba>=0.59
  - voila>=0.5
  # test extras
  - pytest>=8
  - nbval>=0.11
  - playwright>=1.40
  - pip:
      - -e .
