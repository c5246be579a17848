# The paper network with a girth weld at every joint of a straight and a bend: beads 3 mm high, 12 mm wide (foot to
# foot), all round the wall, their crests on the joints.
network:
  name: paper_weld_beads
  inner_radius: 0.1379          # m
  start:
    position: [0.0, 0.0, 0.0]
    direction: [0.0, 0.0, 1.0]
    normal: [1.0, 0.0, 0.0]
  sections:
    - {type: straight, length: 0.550}
    - {type: bend, angle_deg: 90.0, radius: 0.4188, plane_deg: 0.0}    # 657.85 mm of arc
    - {type: straight, length: 0.350}
    - {type: bend, angle_deg: 180.0, radius: 0.4188, plane_deg: 0.0}   # 1315.70 mm of arc
    - {type: straight, length: 0.150}
  features:
    - {type: weld_bead, s: 0.550000, height: 0.003, width: 0.012, name: straight 0 to elbow}
    - {type: weld_bead, s: 1.207850, height: 0.003, width: 0.012, name: elbow to straight 2}
    - {type: weld_bead, s: 1.557850, height: 0.003, width: 0.012, name: straight 2 to U-bend}
    - {type: weld_bead, s: 2.873549, height: 0.003, width: 0.012, name: U-bend to straight 4}
