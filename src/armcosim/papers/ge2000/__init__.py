"""Ge, Huang & Lee 2000: a two-link arm following a line on an object held by a prismatic manipulator."""
