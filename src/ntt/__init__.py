"""NTT: navigation path -> target point -> trajectory."""

__version__ = "0.1.0"
