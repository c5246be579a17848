# The worm's ratio k: each open differential at mu = 30 deg on the paper network with k at half, once and twice the
# shipped 20, the motor at 120 rpm and its servo's gains as shipped (so the loop stiffens with k^2). 6 runs.
study:
  name: gear_ratio
  description: Worm ratio k (10, 20, 40) x drivetrain at mu = 30 deg on the paper network, the servo gains as shipped
  base: paper_mu30
  axes:
    drivetrain: [ood3, mrinspect]
    differential:
      k: [10.0, 20.0, 40.0]
