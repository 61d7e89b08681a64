"""Typed errors of the campaign package; ``auv-campaign`` turns them into one line, exit 2.

A bad campaign file raises :class:`auv_planner.errors.ScenarioError` (the workspace's one
format for file errors: the key, the problem, the value).
"""


class CampaignError(Exception):
    """The campaign cannot start: its output folder is in use, or the cluster is out of
    reach."""
