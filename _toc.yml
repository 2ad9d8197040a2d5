format: jb-book
root: book/intro
parts:
  - caption: Getting started
    chapters:
      - file: book/00_how_to_use
  - caption: Foundations
    chapters:
      - file: book/01_momdp
