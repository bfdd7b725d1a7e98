"""Fotouhi et al. 1999: adaptive computed-torque control of a two-link rigid manipulator."""
