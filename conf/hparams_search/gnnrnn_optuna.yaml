# @package _global_
# Hyper-parameter search for gnnrnn: `python run.py hparams_search=gnnrnn_optuna [data=...] [preset=...]`.
# Hydra's Optuna sweeper (conf/hydra/sweeper/trajpred_optuna.yaml): TPE, 20 trials, minimises the best
# validation ADE; `hydra.sweeper.n_trials=N` changes the budget. Needs `pip install -e '.[cluster]'`.
defaults:
  - override /hydra/sweeper: trajpred_optuna
  - override /model: gnnrnn

hydra:
  mode: MULTIRUN
  sweeper:
    study_name: gnnrnn
    params:
      system.optimizer.lr: tag(log, interval(3e-4, 3e-3))
      model.encoder_hidden: choice(16, 32, 64)
      model.decoder_hidden: choice(32, 64, 128)
