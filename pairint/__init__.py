"""pairint: which people around a robot are together, and how (walking, standing, sitting)."""

__version__ = "0.1.0"
