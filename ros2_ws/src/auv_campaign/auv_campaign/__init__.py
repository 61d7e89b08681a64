"""Monte Carlo campaigns of ``auv-mission`` runs on Dask.

Library API (what ``auv-campaign`` and the formation benchmark call)::

    campaign = load_campaign('sweep.yaml')            # or a mapping; ScenarioError if bad
    rows = run_campaign(campaign, 'out/sweep')        # LocalCluster, one worker per core
    summary = summarise(rows, ids=[r.id for r in campaign.run_specs])
"""

from auv_campaign.campaign import Campaign, Mode, RunSpec, load_campaign, parse_campaign
from auv_campaign.errors import CampaignError
from auv_campaign.execute import run_campaign
from auv_campaign.summary import CampaignSummary, Cell, summarise

__all__ = ['Campaign', 'CampaignError', 'CampaignSummary', 'Cell', 'Mode', 'RunSpec',
           'load_campaign', 'parse_campaign', 'run_campaign', 'summarise']
