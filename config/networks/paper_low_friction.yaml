# The paper's network with a low-friction strip (friction 0.1) along the inner side of the elbow and the
# U-bend (wall angle 0 +- 40 deg from n, the side the bends curve toward): the traction-loss scenario.
network:
  name: paper_low_friction
  inner_radius: 0.1379
  start:
    position: [0.0, 0.0, 0.0]
    direction: [0.0, 0.0, 1.0]
    normal: [1.0, 0.0, 0.0]
  sections:
    - {type: straight, length: 0.550}
    - {type: bend, angle_deg: 90.0, radius: 0.4188, plane_deg: 0.0}
    - {type: straight, length: 0.350}
    - {type: bend, angle_deg: 180.0, radius: 0.4188, plane_deg: 0.0}
    - {type: straight, length: 0.150}
  friction_patches:
    - {section: 1, from_deg: -40.0, to_deg: 40.0, friction: 0.1}
    - {section: 3, from_deg: -40.0, to_deg: 40.0, friction: 0.1}
