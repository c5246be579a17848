# A 2 m straight vertical pipe (tests, straight-line baselines).
network:
  name: straight
  inner_radius: 0.1379
  start:
    position: [0.0, 0.0, 0.0]
    direction: [0.0, 0.0, 1.0]
    normal: [1.0, 0.0, 0.0]
  sections:
    - {type: straight, length: 2.0}
