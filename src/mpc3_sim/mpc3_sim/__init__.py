"""mpc3_sim."""
