"""mpc3_bringup: the scenario runner, the sweep and the launch files of the mpc3 suite."""
