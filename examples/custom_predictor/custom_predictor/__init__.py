"""An example third-party forecaster package for hri-envs."""

from .damped import DampedVelocity

__all__ = ["DampedVelocity"]
