# @package _global_
# Hyper-parameter search for proposed: `python run.py hparams_search=proposed_optuna [data=...] [preset=...]`.
# Hydra's Optuna sweeper (conf/hydra/sweeper/trajpred_optuna.yaml): TPE, 20 trials, minimises the best
# validation ADE; `hydra.sweeper.n_trials=N` changes the budget. Needs `pip install -e '.[cluster]'`.
defaults:
  - override /hydra/sweeper: trajpred_optuna
  - override /model: proposed

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: proposed
    params:
      system.optimizer.lr: tag(log, interval(3e-4, 3e-3))
      encoder.hidden: choice(16, 32, 64)
      model.control_dim: choice(8, 16, 32)
