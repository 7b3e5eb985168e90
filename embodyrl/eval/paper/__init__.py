"""The paper's experiments as one evaluation command (``recipes/evaluate.py experiment=...``):
the config of each (:mod:`.config`), its trials (:mod:`.run`) and its tables and plots
(:mod:`.outputs`)."""
