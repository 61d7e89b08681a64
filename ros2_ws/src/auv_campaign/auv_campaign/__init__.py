"""Monte Carlo campaigns of ``auv-mission`` runs on Dask, and the sweep engine under them.

Library API (what ``auv-campaign`` and the formation benchmark call)::

    campaign = load_campaign('sweep.yaml')            # or a mapping; ScenarioError if bad
    rows = run_campaign(campaign, 'out/sweep')        # LocalCluster, one worker per core
    summary = summarise(rows, ids=[r.id for r in campaign.run_specs])
    # any picklable task: fn(item) per item not settled in the journal, a row per attempt
    rows = run_tasks(fn, items, Journal(path), key=..., record=...)
"""

from auv_campaign.campaign import Campaign, Mode, RunSpec, load_campaign, parse_campaign
from auv_campaign.engine import Session, run_tasks
from auv_campaign.errors import CampaignError
from auv_campaign.execute import run_campaign
from auv_campaign.journal import Journal
from auv_campaign.summary import CampaignSummary, Cell, summarise

__all__ = ['Campaign', 'CampaignError', 'CampaignSummary', 'Cell', 'Journal', 'Mode', 'RunSpec',
           'Session', 'load_campaign', 'parse_campaign', 'run_campaign', 'run_tasks',
           'summarise']
