"""fpfm: fuzzy-tuned potential-field formation control (Elkilany et al., Robotics 2020)."""

__version__ = "0.1.0"
