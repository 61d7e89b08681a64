"""Scenario contract, path cost (eqs. 33-38), GWO and GA planners, planner node."""
