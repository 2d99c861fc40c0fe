# @package _global_
# Hyper-parameter search for trajectron: `python run.py hparams_search=trajectron_optuna [data=...] [preset=...]`.
# Hydra's Optuna sweeper (conf/hydra/sweeper/trajpred_optuna.yaml): TPE, 20 trials, minimises the best
# validation ADE; `hydra.sweeper.n_trials=N` changes the budget. Needs `pip install -e '.[cluster]'`.
defaults:
  - override /hydra/sweeper: trajpred_optuna
  - override /model: trajectron

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: trajectron
    params:
      system.optimizer.lr: tag(log, interval(3e-4, 3e-3))
      model.dec_hidden: choice(64, 128)
      model.kl_weight: tag(log, interval(1.0, 100.0))
