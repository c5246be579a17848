"""mpc3_differential."""
