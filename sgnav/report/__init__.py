"""``sgnav report``: the paper-style comparison table of tracked runs, with intervals, paired tests and plots.

Modules: :mod:`.stats` (bootstrap intervals, exact McNemar, paired bootstrap), :mod:`.runs` (reading runs and
their episode tables from any MLflow tracking URI, merging shards into variants), :mod:`.table` (rows,
Markdown and CSV), :mod:`.calls` (the ``calls.jsonl`` model-call records), :mod:`.plots`, :mod:`.command`.
mlflow and matplotlib are imported only inside the functions that need them.
"""
