# A 3-D chain: bends in different planes (plane_deg turns the bend's inner side about the tangent, from n
# toward b), so the centreline leaves any single plane.
network:
  name: spatial
  inner_radius: 0.1379
  start:
    position: [0.0, 0.0, 0.0]
    direction: [0.0, 0.0, 1.0]
    normal: [1.0, 0.0, 0.0]
  sections:
    - {type: straight, length: 0.5}
    - {type: bend, angle_deg: 90.0, radius: 0.4188, plane_deg: 0.0}    # up -> +x
    - {type: straight, length: 0.4}
    - {type: bend, angle_deg: 90.0, radius: 0.4188, plane_deg: 90.0}   # +x -> toward b
    - {type: straight, length: 0.4}
    - {type: bend, angle_deg: 45.0, radius: 0.5, plane_deg: -135.0}
    - {type: straight, length: 0.3}
