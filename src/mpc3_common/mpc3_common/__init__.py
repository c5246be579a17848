"""mpc3_common: the pure shared core of mpc3 (config, geometry, kinematics, parameter specs, interfaces)."""
