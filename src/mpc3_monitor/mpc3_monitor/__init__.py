"""mpc3_monitor."""
