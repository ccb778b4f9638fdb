"""robot_ipp: informative path planning for mobile WiFi sensing.

Data flows one way: world -> field -> gp -> reward -> env -> planners -> sim -> log -> validate -> cli.
"""

__version__ = "0.1.0"
