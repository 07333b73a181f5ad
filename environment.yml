# conda users: `conda env create -f environment.yml && conda activate multirotor`, then
# `python tools/set_up_clone.py` once (see the README).
# Conda provides CI's Python and pip; every package comes from the same lock as for pip users
# (requirements/lock.txt), so both installs get exactly what CI tests (tests/project/test_policy.py checks).
name: multirotor
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - pip:
      - -c requirements/lock.txt
      - -e .[test]
