format: jb-book
root: book/intro
parts:
  - caption: Getting started
    chapters:
      - file: book/00_how_to_use
  - caption: Foundations
    chapters:
      - file: book/01_momdp
  - caption: Learning from one and from many experts, exactly
    chapters:
      - file: book/02_irl_iq_learn
      - file: book/03_reward_consensus
  - caption: Continuous control
    chapters:
      - file: book/04_moiq_continuous_dst
      - file: book/05_moiq_pa
      - file: book/06_locomotion
