"""Train and evaluate one configuration: ``python run.py encoder=mixed dynamics=koopman``."""
import hydra
from omegaconf import DictConfig

import trajpred.config  # noqa: F401  (registers the ${tp.*} resolvers)
from trajpred.train import main


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def app(cfg: DictConfig) -> float:
    """The best validation ADE: the objective Hydra's Optuna sweeper minimises (inf for a failed run)."""
    best = main(cfg).get("best_val_ADE")
    return float("inf") if best is None else float(best)


if __name__ == "__main__":
    app()
