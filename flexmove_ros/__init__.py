"""flexmove_ros: oscillation-free rest-to-rest moves of flexible objects on an Orthoglide."""

__version__ = "0.1.0"
