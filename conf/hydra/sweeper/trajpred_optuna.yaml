# @package hydra.sweeper
# Hydra's Optuna sweeper with the project's defaults; each conf/hparams_search/<model>_optuna.yaml adds its space.
# The objective is what run.py returns: the best validation ADE (never a test metric).
defaults:
  - optuna
direction: minimize
n_trials: 20
n_jobs: 1
sampler:
  seed: 1234
