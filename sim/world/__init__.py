"""The world: builds the MjModel (table, UR5e + 2F-85, object, collision hulls, cameras); never steps a trial."""
