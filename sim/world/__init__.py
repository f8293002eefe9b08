"""The world: builds the MjModel (table, UR5e + 2F-85, the object and its collision hulls, cameras); never steps a trial."""
