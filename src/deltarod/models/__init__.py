"""The models layer: dynamics models that give the actuator torques along a motion, split into terms.

The generic closed-loop machinery, the exact reference (Pinocchio), the paper's simplified model and its
switches, the second exact engine (MuJoCo) and the reference's self-checks. A model module imports
:mod:`deltarod.core` and :mod:`deltarod.robots`. See docs/architecture.md.
"""
