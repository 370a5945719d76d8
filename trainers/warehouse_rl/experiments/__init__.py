"""Training runs: one run described as data and done (``runner``), many in worker processes (``pool``), run
folders and resuming (``runs``), the learners by name (``registry``) and their ``presets``, and what the logs
give (``analysis``, ``comparison``, ``summaries``)."""
