"""handopt: batch design optimizer for planar robot hands."""

__version__ = "0.2.0"
