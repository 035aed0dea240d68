"""auv-current-env: the R2D4 AUV in ocean currents, as a Gymnasium environment."""

__version__ = "0.1.0"
