# How stiff the modules' springs should be: each drivetrain at mu = 30 deg on the paper network with the springs at
# half, once and twice the shipped 5.6 N/mm (the preload's pretension kept). 12 runs.
study:
  name: spring_stiffness
  description: Spring stiffness (2.8, 5.6, 11.2 N/mm) x drivetrain at mu = 30 deg on the paper network
  base: paper_mu30
  axes:
    drivetrain: [ood3, rigid, mrinspect, predefined]
    robot:
      module.spring.stiffness: [2800.0, 5600.0, 11200.0]
