"""Tuning: one controller's parameters searched with Optuna on a campaign's families.

:mod:`.spec` reads a tuning spec (its docstring gives the format), :mod:`.objective` makes a
trial's runs one number, :mod:`.study` keeps the Optuna study in a journal file and runs its
trials as campaigns on the Dask cluster of :mod:`wmr_dualloop.campaign.runner`. The command
is ``wmr-tune`` (:mod:`wmr_dualloop.tools.tune`).
"""
