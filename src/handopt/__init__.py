"""handopt: batch design optimizer for planar robot hands."""

__version__ = "0.1.0"
