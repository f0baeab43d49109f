"""Serial arms from URDF (Pinocchio) and from the paper's parameters, and their MuJoCo models."""
