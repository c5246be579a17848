# Validation matrix: a short-radius elbow, R / r = 2.5 (R = 344.75 mm in the paper's pipe), vertical to horizontal.
network:
  name: short_radius_elbow
  inner_radius: 0.1379
  start:
    position: [0.0, 0.0, 0.0]
    direction: [0.0, 0.0, 1.0]   # heading up
    normal: [1.0, 0.0, 0.0]
  sections:
    - {type: straight, length: 0.5}
    - {type: bend, angle_deg: 90.0, radius: 0.34475, plane_deg: 0.0}
    - {type: straight, length: 0.5}
  friction_patches: []
