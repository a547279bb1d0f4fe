"""``predictor=learned``: imagination learned from train houses.

- :mod:`.features`: a prediction round as a plain record, and the per-region features the model reads;
- :mod:`.dataset`: ``sgnav imagination-data``, the examples (records + ground truth) of an exploring agent;
- :mod:`.model`: the model, its training (``sgnav imagination-train``) and its checkpoint (torch);
- :mod:`.predictor`: the ``learned`` predictor (torch is imported when it is built, not when it registers).
"""
