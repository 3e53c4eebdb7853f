"""teachbot: teach a robot new spatial relations between objects from a few demonstrations.

An implementation of Mees, Abdo, Mazuran and Burgard, "Metric Learning for Generalizing
Spatial Relations to New Objects" (IROS 2017).
"""

__version__ = "0.1.0"
