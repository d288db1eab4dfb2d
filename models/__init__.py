"""Bundled model files: each module builds a scene from keyword parameters (SI units).

A model file defines ``build(**parameters) -> Scene``; every parameter has a
default and a documented unit. ``nsdyn simulate NAME`` takes a bundled model's
name (``bouncing_ball``) or any model file's path.
"""
