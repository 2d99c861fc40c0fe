# @package _global_
# Hyper-parameter search for mtpgo: `python run.py hparams_search=mtpgo_optuna [data=...] [preset=...]`.
# Hydra's Optuna sweeper (conf/hydra/sweeper/trajpred_optuna.yaml): TPE, 20 trials, minimises the best
# validation ADE; `hydra.sweeper.n_trials=N` changes the budget. Needs `pip install -e '.[cluster]'`.
defaults:
  - override /hydra/sweeper: trajpred_optuna
  - override /model: mtpgo

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: mtpgo
    params:
      system.optimizer.lr: tag(log, interval(3e-4, 3e-3))
      model.hidden: choice(32, 64, 128)
      model.dropout: interval(0.0, 0.3)
