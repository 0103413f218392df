"""The robots layer: one sub-package per robot (today :mod:`deltarod.robots.delta_rod`).

A robot package holds what is the robot's own: its kinematics, its description (URDF, MJCF) generated from its
parameters and its workspace. It imports only :mod:`deltarod.core`. See docs/architecture.md.
"""
