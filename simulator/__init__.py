"""The simulator process: the MuJoCo world, the only holder of ground truth, and owner of lockstep time."""
