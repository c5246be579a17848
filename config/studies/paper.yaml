# The paper sweep as a study: every drivetrain on the paper network at mu = 0, 30 and 60 deg, on the low-friction
# strip and over the wall features; writes docs/results.md as `make sweep` does (36 runs).
study:
  name: paper
  description: The paper's experiment and the drivetrain comparison (docs/results.md)
  report: results
  base: [paper_mu0, paper_mu30, paper_mu60, low_friction_mu0, weld_bead_mu0, weld_bead_mu60, deposit_under_track,
         deposit_between_tracks, reducer_mu0]
  axes:
    drivetrain: [ood3, rigid, mrinspect, predefined]
