# Validation matrix: a horizontal S of two wide 45 deg bends, R / r = 6 (R = 827.4 mm), the second turning back.
network:
  name: wide_s_bend_horizontal
  inner_radius: 0.1379
  start:
    position: [0.0, 0.0, 0.1379]
    direction: [1.0, 0.0, 0.0]   # level
    normal: [0.0, 1.0, 0.0]      # the first bend turns toward +y, in the horizontal plane
  sections:
    - {type: straight, length: 0.4}
    - {type: bend, angle_deg: 45.0, radius: 0.8274, plane_deg: 0.0}
    - {type: straight, length: 0.4}
    - {type: bend, angle_deg: 45.0, radius: 0.8274, plane_deg: 180.0}
    - {type: straight, length: 0.3}
  friction_patches: []
