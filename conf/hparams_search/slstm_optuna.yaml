# @package _global_
# Hyper-parameter search for slstm: `python run.py hparams_search=slstm_optuna [data=...] [preset=...]`.
# Hydra's Optuna sweeper (conf/hydra/sweeper/trajpred_optuna.yaml): TPE, 20 trials, minimises the best
# validation ADE; `hydra.sweeper.n_trials=N` changes the budget. Needs `pip install -e '.[cluster]'`.
defaults:
  - override /hydra/sweeper: trajpred_optuna
  - override /model: slstm

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: slstm
    params:
      system.optimizer.lr: tag(log, interval(3e-4, 3e-3))
      model.hidden: choice(64, 128)
      model.cell_size: interval(2.0, 8.0)
