# Validation matrix: a pipe climbing at 30 deg, then a 180 deg bend (R / r = 4, R = 551.6 mm) turning sideways,
# out of the vertical plane of the climb.
network:
  name: inclined_u_bend
  inner_radius: 0.1379
  start:
    position: [0.0, 0.0, 0.0]
    direction: [0.8660254037844386, 0.0, 0.5]   # 30 deg up
    normal: [0.0, 1.0, 0.0]
  sections:
    - {type: straight, length: 0.4}
    - {type: bend, angle_deg: 180.0, radius: 0.5516, plane_deg: 0.0}
    - {type: straight, length: 0.35}
  friction_patches: []
