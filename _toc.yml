format: jb-book
root: book/intro
parts:
  - caption: Getting started
    chapters:
      - file: book/notation
  - caption: The method
    chapters:
      - file: notebooks/01_bc_maze
      - file: notebooks/02_diffusion_model
      - file: notebooks/03_dbc
  - caption: Back matter
    chapters:
      - file: book/references
