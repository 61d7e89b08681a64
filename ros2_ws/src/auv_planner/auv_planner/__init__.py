"""Scenario contract, path cost (eqs. 33-38), GWO and GA planners, planner node."""

#: The distribution's version, as setup.py declares it (a test checks both agree); read here
#: so naming an optimiser's provenance costs no metadata look-up.
VERSION = '0.1.0'
__version__ = VERSION
