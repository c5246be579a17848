# The paper network with a deposit in the middle of the horizontal straight between the bends: 5 mm high, 50 mm
# long, 40 deg of the wall wide, on the wall's angle 0 (the local n, which there points down: the pipe's floor).
# At mu = 0 track A runs over it; at mu = 60 it lies under the gap between tracks A (60 deg) and C (300 deg).
network:
  name: paper_deposit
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
    - {type: deposit, s: 1.382850, theta_deg: 0.0, angular_width_deg: 40.0, height: 0.005, length: 0.05,
       name: floor deposit}
