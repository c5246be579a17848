# Horizontal 0.6 m straight, a 90 deg elbow in the horizontal plane, 0.6 m straight. The pipe axis sits
# inner_radius above the floor plane z = 0 (heading +x; n = +y, so plane 0 turns toward +y, staying level).
network:
  name: elbow_horizontal
  inner_radius: 0.1379
  start:
    position: [0.0, 0.0, 0.1379]
    direction: [1.0, 0.0, 0.0]
    normal: [0.0, 1.0, 0.0]
  sections:
    - {type: straight, length: 0.6}
    - {type: bend, angle_deg: 90.0, radius: 0.4188, plane_deg: 0.0}
    - {type: straight, length: 0.6}
