# Main config: `python run.py [group=option ...] [key=value ...]`.
defaults:
  - _self_
  - data: sim_highway
  - model: proposed
  - encoder: mixed
  - decoder: graph
  - dynamics: ssm
  - trainer: cpu
  - logger: csv
  - optimizer: adam
  - scheduler: constant
  # ema: validate, keep and test an EMA of the weights (every trainable row; model study, 22 Dec 2026);
  # averaging=none: the raw weights, as every run before that
  - averaging: ema
  - preset: quick
  # after the preset, so a row can keep its own schedule (e.g. mmTransformer's learning rate)
  - experiment: null
  - hparams_search: null

seed: 1234
# torch CPU threads (null = torch's default, one per core; OpenMP waits passively, see trajpred/__init__.py,
# so it stays fast beside other jobs: python -m trajpred.bench.threads).
threads: null
# Resume training from a Lightning checkpoint (path), or null.
ckpt_path: null
# Where simulated / preprocessed data is cached (relative to the working directory).
cache_dir: ${oc.env:TRAJPRED_CACHE,data_cache}
# Sweeps: a job whose run directory already holds an ok record returns at once.
skip_if_done: false
# The horizon every model is built for, from the data config (one place; model files read horizon.*).
horizon:
  pred_len: ${data.pred_len}
  dt: ${tp.div:1.0,${data.sample_rate}}

# Registry labels; set by experiment/*.yaml so reports never parse directory names.
table: null
row: null
label: null

system:
  _target_: trajpred.lit.system.PredictionSystem
  # optimizer, scheduler: the optimizer/ and scheduler/ groups (system.optimizer.lr=..., system.scheduler.gamma=...)
  warmup_epochs: 1
  warmup_loss: l2  # ADE itself (model study s5: better than MSE for Seq2Seq and H8 on all three datasets)
  scored: all
  miss_threshold: 2.0
  point_weight: 1.0  # after warm-up: Gaussian NLL + point_weight x point loss
  nll_trains_mean: true  # false: the NLL trains the covariance only, the point loss the mean
  nll_beta: 0.0  # > 0: beta-NLL, each step's NLL weighted by its detached variance^beta (model study s23); 0: the plain NLL
  warmup_trains_cov: false  # true: the warm-up also fits the covariance by the NLL of the detached mean (model study s25)
  mode_point_weight: 1.0  # after warm-up, a mixture: mixture NLL + mode_point_weight x winner-takes-all ADE (0: MTP-GO's own)

hydra:
  run:
    dir: outputs/runs/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${tp.pid:}_${hydra.runtime.choices.data}_${hydra.runtime.choices.model}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}_${tp.pid:}
    subdir: ${hydra.job.num}
  job:
    chdir: false
