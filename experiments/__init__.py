"""The paper's experiments, shipped with fpfm as package data (``fpfm list``, ``fpfm init``)."""
