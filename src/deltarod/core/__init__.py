"""The core layer: what every other layer builds on, tied to no robot and no model.

Errors and the helpers of their messages, the physical limits and size budgets, the robot's parameters, platform
trajectories, the torque-terms container, the file formats, the output rule (atomic outputs and their manifest),
the optional dependencies and the figures' style. A core module imports only other core modules (and numpy,
PyYAML, matplotlib). See docs/architecture.md.
"""
