# A level pipe with a concentric reducer: 0.5 m of the paper's bore (inner radius 137.9 mm), a taper over 150 mm
# to 129.9 mm (8 mm narrower: the modules go from 5 mm to 13 mm of their 16 mm travel), then 0.55 m of the
# narrower bore.
network:
  name: reducer_level
  inner_radius: 0.1379          # m
  start:
    position: [0.0, 0.0, 0.1379]
    direction: [1.0, 0.0, 0.0]
    normal: [0.0, 1.0, 0.0]
  sections:
    - {type: straight, length: 1.2}
  features:
    - {type: reducer, s: 0.5, length: 0.15, to_radius: 0.1299, name: concentric reducer}
