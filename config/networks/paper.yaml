# The paper's simulation network (ASME B16.9 NPS 11 sch. 40): vertical 550 mm, 90 deg long-radius elbow,
# horizontal 350 mm, 180 deg U-bend, horizontal 150 mm. Both bends lie in one plane and curve the same way
# (toward n), so the inner side of both is the same side of the robot: up, over to horizontal along +x,
# then down and back along -x under the first horizontal.
network:
  name: paper
  inner_radius: 0.1379          # m, pipe inner radius = track contact radius r
  start:
    position: [0.0, 0.0, 0.0]   # m, world frame, z up
    direction: [0.0, 0.0, 1.0]  # heading up
    normal: [1.0, 0.0, 0.0]     # n: the inner side of the elbow
  sections:
    - {type: straight, length: 0.550}
    - {type: bend, angle_deg: 90.0, radius: 0.4188, plane_deg: 0.0}    # 657.85 mm of arc
    - {type: straight, length: 0.350}
    - {type: bend, angle_deg: 180.0, radius: 0.4188, plane_deg: 0.0}   # 1315.70 mm of arc
    - {type: straight, length: 0.150}
  friction_patches: []
