# A small Monte Carlo campaign (auv_campaign/README.md has every key): the two-vehicle tiny
# mission at two dropouts, two seeds each, 4 runs of about 60 s simulated. Run it from the
# repository root (the mission path is relative to this file first, then to the current folder):
#   auv-campaign ros2_ws/src/auv_bringup/config/example-campaign.yaml --out out/campaign
# `--dry-run` lists the runs and flies nothing. Shipped missions may be named instead
# (`missions: [paper-rich-same-source]`): their fleets form only after minutes of simulated
# time, so give them an `until` beyond that (or none).
name: example
missions: [tests/data/tiny-mission.yaml]
seeds: [1, 2]
dropout: [0.0, 0.4]
model: [bernoulli]
faults: {none: []}
until: 90
timeout: 600
