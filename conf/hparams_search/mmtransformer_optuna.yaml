# @package _global_
# Hyper-parameter search for mmtransformer: `python run.py hparams_search=mmtransformer_optuna [data=...] [preset=...]`.
# Hydra's Optuna sweeper (conf/hydra/sweeper/trajpred_optuna.yaml): TPE, 20 trials, minimises the best
# validation ADE; `hydra.sweeper.n_trials=N` changes the budget. Needs `pip install -e '.[cluster]'`.
defaults:
  - override /hydra/sweeper: trajpred_optuna
  - override /model: mmtransformer

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: mmtransformer
    params:
      system.optimizer.lr: tag(log, interval(3e-4, 3e-3))
      model.d_model: choice(64, 128)
      model.social_layers: choice(1, 2)
