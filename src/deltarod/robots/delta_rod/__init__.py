"""The Delta robot with a telescopic rod (Zhang et al. 2022): kinematics of the legs and of the rod, the URDF and
MJCF descriptions, the reachable workspace and the placement of the standard trajectories in it."""
