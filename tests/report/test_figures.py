"""Table figures and sweep training curves, built from fixture runs (no pixel comparison)."""
from __future__ import annotations

import numpy as np
import pytest
from matplotlib.patches import Rectangle

from trajpred.figures.bars import block_values, draw_table
from trajpred.figures.controls import control_components, predicted_acceleration
from trajpred.figures.curves import draw_sweep_curves, epoch_curves, sweep_curves
from trajpred.figures.output import save_figure
from trajpred.report.__main__ import main as report_main
from trajpred.report.collect import collect_runs
from trajpred.report.layout import build_table


def _bars(ax) -> list[Rectangle]:
    return [p for p in ax.patches if isinstance(p, Rectangle) and p.get_width() > 0]


def test_table_figure_bars_are_the_seed_means_with_std_and_the_best_marked(make_run, metrics, tmp_path):
    for seed, (h8, h1) in enumerate([(0.30, 0.50), (0.40, 0.70), (0.35, 0.60)]):
        make_run(f"h8_{seed}", row="H8", seed=seed, values=metrics(h8))
        make_run(f"h1_{seed}", row="H1", seed=seed, values=metrics(h1))
    table = build_table(collect_runs([tmp_path / "outputs"]), "table2", paper=True)
    fig = draw_table(table, title="Table 2")
    ade = fig.axes[0]
    assert ade.get_title() == "ADE (lower is better)"
    heights = sorted(round(b.get_height(), 6) for b in _bars(ade))
    assert heights == [0.35, 0.6]  # the seed means of H8 and H1
    assert block_values(table, "ADE") == {("sim_highway", "H8"): pytest.approx(0.35),
                                          ("sim_highway", "H1"): pytest.approx(0.6)}
    (best,) = [b for b in _bars(ade) if b.get_linewidth() > 0]
    assert best.get_height() == pytest.approx(0.35)  # H8 marked best
    # error bars: ±1 sample std (ddof=1) of H8's seeds, 0.05
    caps = [line for line in ade.lines if line.get_marker() == "_"]
    tops = sorted(y for c in caps for y in c.get_ydata())
    assert any(abs(y - 0.40) < 1e-6 for y in tops) and any(abs(y - 0.30) < 1e-6 for y in tops)
    paper_markers = [line for line in ade.lines if line.get_marker() == "D"]
    assert len(paper_markers) == 2  # the paper's H8 and H1 values as hollow diamonds (sim: highD reference)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"H8", "H1", "paper's value"} <= set(labels)
    paths = save_figure(fig, tmp_path / "fig" / "table2")
    assert [p.suffix for p in paths] == [".png", ".pdf"] and all(p.stat().st_size > 1000 for p in paths)


def test_report_cli_writes_the_figure(make_run, metrics, tmp_path, capsys):
    make_run("a", row="H8", values=metrics(0.3))
    assert report_main(["table2", str(tmp_path / "outputs"), "--figure"]) == 0
    assert (tmp_path / "outputs" / "table2.png").stat().st_size > 1000
    assert (tmp_path / "outputs" / "table2.pdf").is_file()
    assert report_main(["ethucy", str(tmp_path / "outputs"), "--figure"]) == 2


def _log(run_dir, rows):
    (run_dir / "logs").mkdir()
    header = "epoch,step,train/loss_epoch,train/loss_step,val/ADE,val/FDE,val/loss"
    (run_dir / "logs" / "metrics.csv").write_text(header + "\n" + "\n".join(rows) + "\n")


def test_epoch_curves_keep_one_row_per_epoch_and_sweep_figure_has_every_row(make_run, metrics, tmp_path):
    a = make_run("a", row="H8", seed=0, values=metrics(0.3))
    _log(a, ["0,9,,0.9,,,", "0,19,,,0.8,1.6,0.7", "0,19,0.85,,,,", "1,29,,0.6,,,", "1,39,,,0.5,1.1,0.4",
             "1,39,0.55,,,,"])
    curves = epoch_curves(a / "logs" / "metrics.csv")
    assert curves.index.tolist() == [0, 1]
    np.testing.assert_allclose(curves["val/ADE"], [0.8, 0.5])
    np.testing.assert_allclose(curves["train/loss_epoch"], [0.85, 0.55])
    b = make_run("b", row="H1", seed=0, values=metrics(0.5))
    _log(b, ["0,19,,,0.9,1.8,0.8", "0,19,0.95,,,,"])
    runs = sweep_curves(tmp_path / "outputs")
    assert set(runs) == {("sim_highway", "label of H8", "0"), ("sim_highway", "label of H1", "0")}
    fig = draw_sweep_curves(runs, title="sweep")
    (ax,) = fig.axes
    assert sorted(t.get_text() for t in ax.get_legend().get_texts()) == ["label of H1", "label of H8"]
    assert ax.get_ylabel() == "validation ADE (m)"


def test_control_components_and_acceleration_by_hand():
    # Controls varying along one direction only: one component explains everything.
    direction = np.array([3.0, 4.0, 0.0]) / 5.0
    u = (np.arange(6.0).reshape(2, 3, 1) * direction).astype(np.float32)
    scores, explained = control_components(u)
    np.testing.assert_allclose(explained, [1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(np.abs(scores[..., 0].ravel()), np.abs(np.arange(6.0) - 2.5), atol=1e-6)
    acc = predicted_acceleration(np.array([[[2.0, 0.0], [2.0, 1.0]]]), np.array([[1.0, 0.0]]), 0.5)
    np.testing.assert_allclose(acc, [[[2.0, 0.0], [0.0, 2.0]]])


def test_koopman_dynamics_figure_shows_the_lifted_step_and_a3():
    import torch

    from trajpred.bench.model import build_model, compose_model_config
    from trajpred.figures.dynamics import discrete_steps, draw_dynamics

    torch.manual_seed(0)
    model = build_model(compose_model_config(data="sim_highway", model="proposed", dynamics="koopman"))
    steps = discrete_steps(model, 0.2)
    a1 = model.dynamics.A1.detach().double().numpy()
    np.testing.assert_allclose(steps["I + Δt·A1 (lifted step)"], np.eye(a1.shape[0]) + 0.2 * a1)
    mats = {k: v.detach().double().numpy() for k, v in model.interpretability().items()}
    fig = draw_dynamics(mats, steps, title="koopman")
    assert [ax.get_title().split(" ")[0] for ax in fig.axes if ax.images] == ["A1", "B1", "C", "A3", "B3"]
    legend = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    assert legend[1].startswith("I + Δt·A1 (lifted step): ρ = ") and legend[2].startswith("A3 (control step): ρ = ")
