"""Studies: the batch command ``python -m flex_deploy_sim`` and its sub-commands.

``cli``: argument parsing and dispatch; ``batch``: ``simulate`` (a run to CSV or MCAP).
The study, sweep, plot and modes commands live here too. The top layer: it may use every
other one.
"""
