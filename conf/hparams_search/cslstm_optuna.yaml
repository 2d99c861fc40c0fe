# @package _global_
# Hyper-parameter search for cslstm: `python run.py hparams_search=cslstm_optuna [data=...] [preset=...]`.
# Hydra's Optuna sweeper (conf/hydra/sweeper/trajpred_optuna.yaml): TPE, 20 trials, minimises the best
# validation ADE; `hydra.sweeper.n_trials=N` changes the budget. Needs `pip install -e '.[cluster]'`.
defaults:
  - override /hydra/sweeper: trajpred_optuna
  - override /model: cslstm

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: cslstm
    params:
      system.optimizer.lr: tag(log, interval(3e-4, 3e-3))
      model.encoder_hidden: choice(32, 64, 128)
      model.decoder_hidden: choice(64, 128)
