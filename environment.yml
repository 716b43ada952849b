# Conda environment for dbc-lite (the same packages as pyproject.toml; tests/test_packaging.py
# keeps them in sync). torch is pinned to the CPU wheel used on our machines.
name: dbc-lite
channels:
  - conda-forge
dependencies:
  - python>=3.10,<3.13
  - pip
  - pip:
      - torch==2.13.0
      - numpy>=1.24
      - gymnasium>=1.0,<1.5
      - gymnasium-robotics>=1.4,<1.5
      - mujoco>=3.3,<3.12
      - pandas>=2.0
      - matplotlib>=3.7
      - tqdm>=4.60
      - scipy>=1.15,<2
      - jupyter-book>=1.0,<2
      - ipykernel>=6
      - jupytext>=1.16,<2
      - pytest>=8
      - nbmake>=1.5
      - pytest-xdist>=3.5
      - pyyaml>=6
      - selenium>=4.15
      - import-linter>=2.1,<3
      - minari[hdf5]>=0.5.4,<0.6
      - ray>=2.9,<3
      - -e .
