format: jb-book
root: book/intro
parts:
  - caption: Getting started
    chapters:
      - file: book/notation
  - caption: The method
    numbered: true
    chapters:
      - file: notebooks/01_bc_maze
      - file: notebooks/02_diffusion_model
      - file: notebooks/03_dbc
  - caption: Why model the joint?
    numbered: true
    chapters:
      - file: notebooks/04_generalization
      - file: notebooks/05_manifold_overfitting
  - caption: Design choices
    numbered: true
    chapters:
      - file: notebooks/06_generative_models
      - file: notebooks/07_ablations
  - caption: Table 1
    numbered: true
    chapters:
      - file: notebooks/08_benchmark
  - caption: Beyond the paper
    numbered: true
    chapters:
      - file: notebooks/09_where_dbc_helps
  - caption: The verdicts
    chapters:
      - file: book/claims
  - caption: Back matter
    chapters:
      - file: book/instructors
      - file: book/run_it_yourself
      - file: book/where_numbers_come_from
      - file: book/references
