# Validation matrix: a 3-D chain of four bends in four planes, R / r from 2.5 to 5, from a vertical start.
network:
  name: chain_3d
  inner_radius: 0.1379
  start:
    position: [0.0, 0.0, 0.0]
    direction: [0.0, 0.0, 1.0]   # heading up
    normal: [1.0, 0.0, 0.0]
  sections:
    - {type: straight, length: 0.4}
    - {type: bend, angle_deg: 90.0, radius: 0.4188, plane_deg: 0.0}     # R / r = 3.04, up -> level
    - {type: straight, length: 0.3}
    - {type: bend, angle_deg: 90.0, radius: 0.34475, plane_deg: 90.0}   # R / r = 2.5, sideways
    - {type: straight, length: 0.3}
    - {type: bend, angle_deg: 45.0, radius: 0.6895, plane_deg: -120.0}  # R / r = 5, down and across
    - {type: straight, length: 0.3}
    - {type: bend, angle_deg: 90.0, radius: 0.5516, plane_deg: 180.0}   # R / r = 4
    - {type: straight, length: 0.3}
  friction_patches: []
