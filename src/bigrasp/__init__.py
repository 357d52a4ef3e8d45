"""bigrasp: bimanual grasp planning from human single-hand grasp preference."""

__version__ = "0.1.0"
