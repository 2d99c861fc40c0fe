"""Export and plot a finished run: a tiny proposed-model run made with ``run.py`` in a subprocess."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from support.synthetic import write_round_recordings
from trajpred.errors import TrajpredError

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def proposed_run(tmp_path_factory) -> Path:
    """A trained run of the paper's formulation, whose exported matrices are its raw parameters."""
    return _trained_run(tmp_path_factory, "dynamics.structure=free", "decoder.stable=false")


@pytest.fixture(scope="module")
def default_run(tmp_path_factory) -> Path:
    """A trained run of the default proposed model (kinematic A, stable A3)."""
    return _trained_run(tmp_path_factory)


def _trained_run(tmp_path_factory, *extra: str) -> Path:
    tmp = tmp_path_factory.mktemp("export_plot")
    raw = write_round_recordings(tmp / "raw", n_frames=2500)
    run_dir = tmp / "run"
    proc = subprocess.run(
        [sys.executable, str(REPO / "run.py"), "data=round", f"data.raw_dir={raw}", "data.recordings=null",
         "data.stride=25", "data.num_workers=0", "data.preprocess_workers=1", "preset=tiny", "model=proposed",
         "encoder.hidden=16", "model.control_dim=8", "trainer.limit_train_batches=1",
         "trainer.limit_val_batches=1", "trainer.limit_test_batches=1",
         f"cache_dir={tmp / 'cache'}", f"hydra.run.dir={run_dir}", *extra],
        cwd=REPO, capture_output=True, text=True, timeout=300,
        env={**os.environ, "OMP_NUM_THREADS": "1"})  # tiny batches: one thread is far faster on a busy machine
    assert proc.returncode == 0, proc.stderr[-3000:]
    return run_dir


def test_export_matches_checkpoint_and_has_controls(proposed_run, tmp_path):
    from trajpred.runs.export import export_run
    from trajpred.runs.load import find_checkpoint

    paths = export_run(proposed_run, scenes=2, out=tmp_path / "export", log=lambda *_: None)
    assert paths["pt"].is_file() and paths["json"].is_file()
    assert not [p for p in (tmp_path / "export").iterdir() if p.name.startswith(".")]  # no temp files left
    data = torch.load(paths["pt"], weights_only=True)
    summary = json.loads(paths["json"].read_text())

    ckpt = find_checkpoint(proposed_run)
    assert ckpt.name.startswith("best-")
    state = torch.load(ckpt, map_location="cpu", weights_only=True)["state_dict"]
    expected = {"A": "model.dynamics.A", "B": "model.dynamics.B", "A3": "model.decoder.A3", "B3": "model.decoder.B3"}
    assert set(data["matrices"]) == set(expected) and data["has_interpretability"]
    for name, key in expected.items():
        assert torch.equal(data["matrices"][name], state[key]), name
        np.testing.assert_allclose(summary["matrices"][name]["values"], state[key].numpy(), atol=1e-5)
    assert data["matrices"]["B"].shape == (4, 8) and data["matrices"]["A3"].shape == (8, 8)
    assert len(summary["matrices"]["A"]["eigenvalues"]) == 4

    assert len(data["scenes"]) == 2 and summary["num_scenes"] == 2
    for scene, info in zip(data["scenes"], summary["scenes"]):
        n = scene["x"].shape[0]
        assert scene["u"].shape == (n, 25, 8)
        assert scene["mean"].shape == (n, 25, 2) and scene["cov"].shape == (n, 25, 2, 2)
        assert torch.equal(scene["gt"], scene["y"][..., :2]) and scene["fut_mask"].shape == (n, 25)
        assert scene["target_mask"][0] and scene["target_mask"].sum() == 1
        assert info["shapes"]["u"] == [n, 25, 8] and info["num_agents"] == n
        assert scene["mode_mean"] is None and scene["mode_prob"] is None and info["shapes"]["mode_mean"] is None
        assert info["recording"] in ("00", "01") and info["agents"][0]["target"]


def test_plot_draws_every_figure_that_applies_to_the_run(proposed_run, capsys):
    import matplotlib.image

    from trajpred.runs.plot import main

    assert main([str(proposed_run), "--scenes", "2"]) == 0
    printed = capsys.readouterr().out.split()
    plots = proposed_run / "plots"
    stems = ["test_scene_000", "test_scene_001", "controls_scene_000", "controls_scene_001", "dynamics", "curves"]
    expected = sorted(str(plots / f"{stem}.{fmt}") for stem in stems for fmt in ("png", "pdf"))
    assert sorted(printed) == expected
    for path in map(Path, expected):
        assert path.stat().st_size > 1000
        if path.suffix == ".png":
            img = matplotlib.image.imread(path)
            assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100 and img.std() > 0


def test_run_figures_have_their_axes_and_legends(proposed_run):
    from trajpred.figures import controls, curves, dynamics
    from trajpred.figures.scene import draw_compare, draw_scene
    from trajpred.runs.load import first_scenes, load_run, predict_scenes

    cfg, dm, system = load_run(proposed_run)
    (_, sample), = first_scenes(dm, 1)
    (pred,) = predict_scenes(system, [sample])
    scene = draw_scene(sample, pred, title="t")
    labels = [t.get_text() for t in scene.axes[0].get_legend().get_texts()]
    assert "predicted mean (target)" in labels and "2σ ellipse every 5 steps" in labels
    u, state = pred.extras["u"].numpy(), pred.extras["state"].numpy()
    fig = controls.draw_controls(u=u, velocity=state[..., 2:4], last_velocity=sample.x[:, -1, 2:4].numpy(),
                                 target=sample.target_mask.numpy(), dt=0.2, title="c")
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0].startswith("control, principal component 1") and "% of variance" in titles[0]
    assert titles[2] == "predicted acceleration ax (sample frame)" and fig.axes[2].get_ylabel() == "ax (m/s²)"
    # the acceleration drawn is the finite difference of the predicted velocity
    np.testing.assert_allclose(fig.axes[2].lines[-1].get_ydata(),
                               controls.predicted_acceleration(state[..., 2:4], sample.x[:, -1, 2:4].numpy(),
                                                               0.2)[0, :, 0], rtol=1e-5, atol=1e-5)
    steps = dynamics.discrete_steps(system.model, 0.2)
    assert set(steps) == {"F = dψ/ds (state step)", "A3 (control step)"}
    a = system.model.dynamics.A.detach().double().numpy()
    np.testing.assert_allclose(steps["F = dψ/ds (state step)"], np.eye(4) + 0.2 * a, atol=1e-6)  # Euler: I + dt A
    mats = {k: v.detach().double().numpy() for k, v in system.model.interpretability().items()}
    fig = dynamics.draw_dynamics(mats, steps, title="d")
    assert [ax.get_title() for ax in fig.axes if ax.images] == ["A 4×4", "B 4×8", "A3 8×8", "B3 8×64"]
    legend = [t.get_text() for t in fig.axes[-1].get_legend().get_texts()]
    assert legend[0] == "unit circle" and legend[1].startswith("F = dψ/ds (state step): ρ = ")
    rho = float(np.abs(np.linalg.eigvals(steps["A3 (control step)"])).max())
    assert f"ρ = {rho:.4f}" in legend[2]
    log = curves.find_log(proposed_run)
    frame = curves.epoch_curves(log)
    assert frame["val/ADE"].notna().all() and len(frame) == int(cfg.trainer.max_epochs)
    compare = draw_compare(sample, {"one": pred, "two": pred}, title="x")
    assert [ax.get_title().split(":")[0] for ax in compare.axes if ax.get_visible()] == ["one", "two"]
    assert compare.axes[0].get_xlim() == compare.axes[1].get_xlim()  # one shared window


def test_plot_compare_draws_both_runs_side_by_side(proposed_run, default_run, tmp_path, capsys):
    from trajpred.runs.plot import main

    assert main([str(proposed_run), "--scenes", "1", "--out", str(tmp_path), "--compare", str(default_run)]) == 0
    assert (tmp_path / "compare_scene_000.png").stat().st_size > 1000
    other = tmp_path / "other"
    other.mkdir()
    (other / "config.yaml").write_text((default_run / "config.yaml").read_text().replace("obs_len: 15", "obs_len: 14"))
    (other / "checkpoints").symlink_to(default_run / "checkpoints")
    capsys.readouterr()
    assert main([str(proposed_run), "--scenes", "1", "--out", str(tmp_path), "--compare", str(other)]) == 2
    assert "data.obs_len=14 differs" in capsys.readouterr().err


def test_a_highway_scene_gets_a_stretched_lateral_axis():
    from trajpred.figures.scene import scene_limits

    pts = np.array([[0.0, 0.0], [200.0, 3.5], [100.0, 1.0]])
    xlim, ylim, stretch = scene_limits(pts, aspect=1.0)
    assert stretch > 5 and xlim[0] < 0 and xlim[1] > 200 and ylim[0] < 0 and ylim[1] > 3.5
    # on screen, a metre of y is `stretch` times a metre of x
    assert (xlim[1] - xlim[0]) / (ylim[1] - ylim[0]) == pytest.approx(stretch)
    square = np.array([[0.0, 0.0], [20.0, 15.0]])
    xlim, ylim, stretch = scene_limits(square, aspect=1.0)
    assert stretch == 1.0 and (xlim[1] - xlim[0]) == pytest.approx(ylim[1] - ylim[0])


def test_ellipse_axes_by_hand():
    from trajpred.figures.scene import CHI2_95_2DOF_SCALE, ellipse_axes, ellipse_steps

    major, minor, angle = ellipse_axes(np.diag([4.0, 1.0]), 2.0)
    assert (major, minor) == pytest.approx((4.0, 2.0)) and angle % 180 == pytest.approx(0.0, abs=1e-9)
    major, minor, angle = ellipse_axes(torch.diag(torch.tensor([1.0, 9.0])), 2.0)
    assert (major, minor) == pytest.approx((6.0, 2.0)) and angle % 180 == pytest.approx(90.0)
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    rot = np.array([[c, -s], [s, c]])
    major, minor, angle = ellipse_axes(rot @ np.diag([9.0, 1.0]) @ rot.T, 2.0)
    assert (major, minor) == pytest.approx((6.0, 2.0)) and angle % 180 == pytest.approx(30.0)
    # 95 % region of a 2-D Gaussian: P(chi2_2 <= k^2) = 1 - exp(-k^2 / 2)
    assert 1 - math.exp(-CHI2_95_2DOF_SCALE**2 / 2) == pytest.approx(0.95)
    assert ellipse_steps(25, 5) == [4, 9, 14, 19, 24] and ellipse_steps(7, 5) == [4, 6]


def test_model_without_interpretability_exports_predictions_only(proposed_run, tmp_path):
    """A CV baseline run (config + checkpoints/last.ckpt), made from the proposed run's config."""
    from trajpred.runs.export import export_run
    from trajpred.models.baselines.kinematic import ConstantVelocity

    cfg = yaml.safe_load((proposed_run / "config.yaml").read_text())
    cfg["model"] = {"_target_": "trajpred.models.baselines.kinematic.ConstantVelocity", "pred_len": 25, "dt": 0.2}
    run_dir = tmp_path / "cv"
    (run_dir / "checkpoints").mkdir(parents=True)
    (run_dir / "config.yaml").write_text(yaml.safe_dump(cfg))
    cv = ConstantVelocity(pred_len=25, dt=0.2)
    cv.noise_cov.mul_(3.0)
    state = {f"model.{k}": v for k, v in cv.state_dict().items()}  # a Lightning checkpoint of the system
    torch.save({"state_dict": state}, run_dir / "checkpoints" / "last.ckpt")

    lines: list[str] = []
    paths = export_run(run_dir, scenes=1, log=lines.append)
    assert paths["pt"].parent == run_dir / "export"
    assert "no interpretability()" in lines[0] and "predictions only" in lines[0]
    data = torch.load(paths["pt"], weights_only=True)
    assert data["matrices"] == {} and not data["has_interpretability"]
    scene = data["scenes"][0]
    assert scene["u"] is None and scene["mean"].shape[1:] == (25, 2)
    assert torch.allclose(scene["cov"][0], 3.0 * torch.eye(2).expand(25, 2, 2))  # weights came from last.ckpt
    assert json.loads(paths["json"].read_text())["matrices"] == {}


def test_not_a_run_gives_one_clear_line(proposed_run, tmp_path, capsys):
    from trajpred.runs.export import main as export_main
    from trajpred.runs.load import load_run
    from trajpred.runs.plot import main as plot_main

    with pytest.raises(TrajpredError, match="not a run directory"):
        load_run(tmp_path)
    assert export_main([str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "not a run directory" in err and len(err.splitlines()) == 1
    assert plot_main([str(tmp_path / "missing")]) == 2
    assert "no such directory" in capsys.readouterr().err

    no_ckpt = tmp_path / "no_ckpt"
    no_ckpt.mkdir()
    (no_ckpt / "config.yaml").write_text((proposed_run / "config.yaml").read_text())
    with pytest.raises(TrajpredError, match="no checkpoint"):
        load_run(no_ckpt)


def test_rescore_reproduces_the_run_and_keeps_the_old_metrics(proposed_run, tmp_path, capsys):
    import shutil

    from trajpred.runs.rescore import main as rescore_main

    run_dir = tmp_path / "copy"
    shutil.copytree(proposed_run, run_dir)
    before = json.loads((run_dir / "metrics.json").read_text())
    assert {"encoder", "decoder", "dynamics"} <= set(before["choices"])  # the parts the proposed model built
    entries = sorted(p.name for p in run_dir.iterdir())
    assert rescore_main([str(run_dir)]) == 0
    after = json.loads((run_dir / "metrics.json").read_text())
    assert after["rescored"]["previous_metrics"] == before["metrics"]
    (dataset, old), = before["metrics"].items()
    for name, value in old.items():  # same checkpoint, same test split, same metrics
        assert after["metrics"][dataset][name] == pytest.approx(value, rel=1e-5), name
    assert sorted(p.name for p in run_dir.iterdir()) == entries  # no temporary file left behind
    # a run that did not finish is refused with one line, and its record is untouched
    failed = tmp_path / "failed"
    failed.mkdir()
    (failed / "metrics.json").write_text(json.dumps({"status": "failed", "metrics": {}}))
    assert rescore_main([str(failed)]) == 2
    assert "only finished runs can be rescored" in capsys.readouterr().err
    assert json.loads((failed / "metrics.json").read_text()) == {"status": "failed", "metrics": {}}


def test_export_of_the_default_model_gives_its_effective_stable_matrices(default_run, tmp_path):
    from trajpred.runs.export import export_run

    paths = export_run(default_run, scenes=1, out=tmp_path / "export", log=lambda *_: None)
    mats = torch.load(paths["pt"], weights_only=True)["matrices"]
    a, a3 = mats["A"].double(), mats["A3"].double()
    torch.testing.assert_close(a[:, :2], torch.zeros(4, 2, dtype=torch.float64))  # A never reads positions
    torch.testing.assert_close(a[:2, 2:], torch.eye(2, dtype=torch.float64))
    dt = 0.2
    assert torch.linalg.eigvals(torch.eye(4, dtype=torch.float64) + a * dt).abs().max() <= 1 + 1e-9
    assert torch.linalg.matrix_norm(a3, ord=2) <= 1 + 1e-6


def test_a_run_from_before_the_optimiser_groups_loads_with_what_it_trained_under(default_run, tmp_path):
    # Such a run's config says system.lr / weight_decay / lr_decay; loading it must not fail on the old names.
    import shutil

    from trajpred.runs.load import first_scenes, load_run, predict_scenes

    old = tmp_path / "old_run"
    shutil.copytree(default_run, old)
    cfg = yaml.safe_load((old / "config.yaml").read_text())
    cfg["system"].pop("optimizer")
    cfg["system"].pop("scheduler")
    cfg["system"].update(lr=3e-3, weight_decay=1e-5, lr_decay=0.9)
    (old / "config.yaml").write_text(yaml.safe_dump(cfg))
    _, dm, system = load_run(old)
    optimizer = system.configure_optimizers()
    adam, sched = optimizer["optimizer"], optimizer["lr_scheduler"]["scheduler"]
    assert isinstance(adam, torch.optim.Adam) and adam.defaults["lr"] == 3e-3 and adam.defaults["weight_decay"] == 1e-5
    assert isinstance(sched, torch.optim.lr_scheduler.ExponentialLR) and sched.gamma == 0.9
    _, dm_new, system_new = load_run(default_run)
    (_, sample), = first_scenes(dm, 1)
    (a,), (b,) = predict_scenes(system, [sample]), predict_scenes(system_new, [sample])
    torch.testing.assert_close(a.mean, b.mean, rtol=0, atol=0)


def test_step_errors_by_hand():
    from trajpred.runs.horizon import step_errors

    pred = torch.tensor([[[0.0, 0.0], [3.0, 4.0]], [[1.0, 0.0], [9.0, 9.0]]])
    target = torch.zeros(2, 2, 2)
    mask = torch.tensor([[True, True], [True, False]])
    total, count = step_errors(pred, target, mask)
    assert total.tolist() == [1.0, 5.0] and count.tolist() == [2.0, 1.0]  # the masked (9, 9) never counts


def test_horizon_curve_is_the_per_step_error_of_the_runs_predictions(default_run, capsys, tmp_path):
    from trajpred.runs.horizon import horizon_curve, main
    from trajpred.runs.load import load_run, predict_scenes

    curve = horizon_curve(default_run, batch_size=3)
    _, dm, system = load_run(default_run)
    samples = [dm.datasets["test"][i] for i in range(len(dm.datasets["test"]))]
    total = torch.zeros(curve.shape[0], dtype=torch.float64)
    count = torch.zeros_like(total)
    for sample, pred in zip(samples, predict_scenes(system, samples)):
        m = sample.fut_mask
        err = (pred.mean.double() - sample.y[..., :2].double()).norm(dim=-1)
        total += (err * m).sum(0)
        count += m.sum(0)
    torch.testing.assert_close(curve, total / count, rtol=1e-6, atol=1e-6)
    assert main([str(default_run), "--every", "10", "--figure", str(tmp_path / "horizon")]) == 0
    out = capsys.readouterr().out
    assert "step 10" in out and f"step {curve.shape[0]}" in out and f"{float(curve[9]):.3f}" in out
    assert "seeds" in out and (tmp_path / "horizon.png").stat().st_size > 0 and (tmp_path / "horizon.pdf").exists()
    # a run that does not load: its error, exit 2, and no figure that silently lacks its row
    assert main([str(default_run), str(tmp_path / "missing"), "--figure", str(tmp_path / "partial")]) == 2
    assert "no figure was written" in capsys.readouterr().err and not list(tmp_path.glob("partial.*"))
    assert main([str(default_run), "--every", "0"]) == 2


def test_horizon_rows_pool_seeds_by_their_registry_label(tmp_path, capsys):
    from trajpred.figures.horizon import draw_horizon
    from trajpred.runs.horizon import _mean_std, row_curves
    from trajpred.runs.record import RunRecord

    curves = {}
    for name, label, dataset, values in (("a0", "H8", "round", [1.0, 2.0]), ("a1", "H8", "round", [3.0, 6.0]),
                                         ("b0", "Seq2Seq", "round", [2.0, 2.0]), ("c0", "H8", "highway", [0.5, 1.0])):
        (tmp_path / name).mkdir()
        RunRecord(status="ok", table="study", row=label.lower(), label=label, seed=0,
                  metrics={dataset: {"ADE": 1.0}}).write(tmp_path / name)
        curves[str(tmp_path / name)] = torch.tensor(values, dtype=torch.float64)
    pooled = row_curves(curves)
    assert list(pooled) == [("round", "H8"), ("round", "Seq2Seq"), ("highway", "H8")]
    assert pooled[("round", "H8")].tolist() == [[1.0, 2.0], [3.0, 6.0]]
    assert _mean_std(pooled[("round", "H8")], 1) == "4.000 ± 2.828"  # mean 4, sample std sqrt(8)
    assert _mean_std(pooled[("round", "Seq2Seq")], 0) == "2.000"
    fig = draw_horizon(pooled, dt=0.2)
    left, right = fig.axes[0], fig.axes[1]  # the round panels
    line_h8, line_s2s = right.lines[0], right.lines[1]
    assert line_h8.get_ydata().tolist() == [1.0, 1.0]  # the first row is the reference
    assert line_s2s.get_ydata().tolist() == [1.0, 0.5]  # Seq2Seq [2, 2] against H8's mean [2, 4]
    assert left.lines[0].get_xdata().tolist() == pytest.approx([0.2, 0.4])
    assert right.get_title() == "relative to H8"
    curves[str(tmp_path / "a1")] = torch.zeros(3, dtype=torch.float64)
    with pytest.raises(TrajpredError, match="H8 on round: its runs predict different horizons"):
        row_curves(curves)


def test_horizon_figure_cuts_a_long_row_label_at_a_word():
    from trajpred.figures.horizon import LABEL_WIDTH, draw_horizon, short_label

    label = "+ a linear skip from the last 8 steps' kinematics to the control, beside the Mamba model (on s22)"
    assert short_label(label) == "+ a linear skip from the last 8 steps' …"  # cut at a word, marked
    assert len(short_label(label)) <= LABEL_WIDTH and short_label("H8") == "H8"
    fig = draw_horizon({("round", label): torch.ones(1, 3, dtype=torch.float64)})
    legend = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert legend == [f"{short_label(label)} (1 seed)"]
    assert fig.axes[1].get_title() == f"relative to {short_label(label)}"


def test_horizon_eth_ucy_average_is_the_scene_mean_per_seed_with_every_scene(tmp_path):
    from trajpred.runs.horizon import eth_ucy_averages
    from trajpred.runs.record import RunRecord

    curves = {}
    for label, seed, scene, values in (("H8", 0, "eth", [1.0, 3.0]), ("H8", 0, "hotel", [3.0, 5.0]),
                                       ("H8", 1, "eth", [2.0, 2.0]), ("H8", 1, "hotel", [4.0, 8.0]),
                                       ("H8", 2, "eth", [9.0, 9.0]),  # seed 2 lacks HOTEL: left out
                                       ("CV", 0, "eth", [5.0, 5.0]),  # no HOTEL at all: no average
                                       ("H8", 0, None, [7.0, 7.0])):  # not an ETH/UCY run
        run = tmp_path / f"{label}{seed}{scene}"
        run.mkdir()
        dataset = f"eth_ucy_{scene}" if scene else "sim_round"
        RunRecord(status="ok", table="table1", row=label.lower(), label=label, seed=seed,
                  metrics={dataset: {"ADE": 1.0}}).write(run)
        curves[str(run)] = torch.tensor(values, dtype=torch.float64)
    averages = eth_ucy_averages(curves)
    assert list(averages) == [("eth_ucy (2-scene average)", "H8")]
    assert averages[("eth_ucy (2-scene average)", "H8")].tolist() == [[2.0, 4.0], [3.0, 5.0]]
    assert eth_ucy_averages({str(tmp_path / "H80None"): curves[str(tmp_path / "H80None")]}) == {}
    twice = tmp_path / "again"
    twice.mkdir()
    RunRecord(status="ok", table="table1", row="h8", label="H8", seed=0, metrics={"eth_ucy_eth": {"ADE": 1.0}}).write(twice)
    with pytest.raises(TrajpredError, match="H8 on eth_ucy_eth: two runs of seed 0 given"):
        eth_ucy_averages({**curves, str(twice): torch.zeros(2, dtype=torch.float64)})
    curves[str(tmp_path / "H81hotel")] = torch.zeros(3, dtype=torch.float64)
    with pytest.raises(TrajpredError, match="H8 on ETH/UCY: its scenes' runs predict different horizons"):
        eth_ucy_averages(curves)


def test_speed_breakdown_by_hand():
    from trajpred.runs.speed import speed_breakdown

    # dt 1, 2 steps. Agent 0 stands (v 0) and the model drifts it 1 m along x; agent 1 walks at 1 m/s along y
    # and the model predicts half of constant velocity's reach while the truth goes 1.5x as far.
    state = torch.tensor([[0.0, 0.0, 0.0, 0.0], [10.0, 0.0, 0.0, 1.0]])
    pred = torch.tensor([[[1.0, 0.0], [1.0, 0.0]], [[10.0, 0.5], [10.0, 1.0]]])
    truth = torch.tensor([[[0.0, 0.0], [0.0, 0.0]], [[10.0, 1.5], [10.0, 3.0]]])
    rows = speed_breakdown(pred, truth, state, dt=1.0, edges=(0.0, 0.5))
    stand, walk = rows
    assert (stand["lo"], stand["hi"], stand["n"], walk["n"], walk["hi"]) == (0.0, 0.5, 1, 1, float("inf"))
    assert stand["ade"] == 1.0 and stand["ade_cv"] == 0.0  # CV keeps a standing agent where it is
    assert math.isnan(stand["ratio"]) and math.isnan(stand["ratio_true"])  # no heading to go along
    assert walk["ade"] == pytest.approx((1.0 + 2.0) / 2) and walk["ade_cv"] == pytest.approx((0.5 + 1.0) / 2)
    assert walk["ratio"] == pytest.approx(0.5) and walk["ratio_true"] == pytest.approx(1.5)
    assert math.isnan(stand["along_heading"])  # no heading given
    # headings: agent 0 faces +x (its drift is along it), agent 1 faces -y (against its walk)
    stand, walk = speed_breakdown(pred, truth, state, dt=1.0, edges=(0.0, 0.5),
                                  heading=torch.tensor([0.0, -math.pi / 2]))
    assert stand["along_heading"] == pytest.approx(1.0) and stand["along_heading_true"] == 0.0
    assert walk["along_heading"] == pytest.approx(-1.0) and walk["along_heading_true"] == pytest.approx(-3.0)
    empty = speed_breakdown(pred, truth, state, dt=1.0, edges=(0.0, 5.0, 9.0))
    assert empty[1]["n"] == 0 and math.isnan(empty[1]["ade"])
    with pytest.raises(TrajpredError, match="must increase from 0"):
        speed_breakdown(pred, truth, state, dt=1.0, edges=(0.5, 0.2))


def test_speed_breakdown_of_a_run_counts_its_fully_scored_agents(default_run, capsys):
    from trajpred.runs.speed import main, run_breakdown

    rows = run_breakdown(default_run, edges=(0.0, 10.0, 25.0))
    assert sum(r["n"] for r in rows) > 0 and all(r["ade"] > 0 or r["n"] == 0 for r in rows)
    assert main([str(default_run), "--edges", "0,10,25"]) == 0
    out = capsys.readouterr().out
    assert "along-track" in out and "along heading (m)" in out
    assert main([str(default_run), "--edges", "0,x"]) == 2 and "comma-separated" in capsys.readouterr().err


def test_a_multimodal_prediction_draws_the_targets_modes_with_their_probabilities():
    from trajpred.contract import Prediction
    from trajpred.data.synthetic import synthetic_scene
    from trajpred.figures.scene import draw_scene, mode_alphas

    sample = synthetic_scene(nodes=3, obs_len=4, pred_len=5, dt=0.2, generator=torch.Generator().manual_seed(0))
    t = int(sample.target_mask.nonzero()[0, 0])
    base = sample.x[:, -1:, :2]  # [A, 1, 2]
    steps = torch.arange(1, 6, dtype=torch.float32)[None, :, None]
    # mode k turns by k - 1 m a step sideways; the target's third mode goes 40 m sideways: the window must show it
    mode_mean = torch.stack([base + steps * torch.tensor([1.0, float(k - 1)]) for k in range(3)], dim=1)
    mode_mean[t, 2] = base[t] + steps[0] * torch.tensor([1.0, 8.0])
    prob = torch.tensor([0.2, 0.5, 0.3]).expand(sample.num_nodes, 3)
    pred = Prediction.from_modes(mode_mean, prob)
    fig = draw_scene(sample, pred, title="t")
    ax = fig.axes[0]
    assert sorted(a.get_text() for a in ax.texts if a.get_text()[:2] == "0.") == ["0.20", "0.30", "0.50"]
    dotted = [line for line in ax.get_lines() if line.get_linestyle() == ":"]
    assert len(dotted) == 3  # the target's modes only
    np.testing.assert_allclose(sorted(line.get_alpha() for line in dotted), [0.55, 0.7, 1.0])
    np.testing.assert_allclose(mode_alphas(np.array([0.2, 0.5, 0.3])), [0.55, 1.0, 0.7])
    assert ax.get_ylim()[1] >= float(mode_mean[t, 2, -1, 1])
    assert "modes (target), probability at end" in [x.get_text() for x in ax.get_legend().get_texts()]
    # a one-mode prediction draws no mode lines
    plain = draw_scene(sample, Prediction(mean=pred.mean), title="t")
    assert not [line for line in plain.axes[0].get_lines() if line.get_linestyle() == ":"]


def test_per_mode_controls_are_drawn_at_the_most_probable_mode():
    """MTP-GO leaves its controls and states per mode ([A, K, T, ...]); the controls figure takes each agent's
    most probable mode (it raised a reshape error before)."""
    from trajpred.contract import Prediction
    from trajpred.runs.load import controls_and_states

    u = torch.arange(2 * 3 * 4 * 2, dtype=torch.float32).reshape(2, 3, 4, 2)
    state = torch.arange(2 * 3 * 4 * 4, dtype=torch.float32).reshape(2, 3, 4, 4)
    prob = torch.tensor([[0.1, 0.7, 0.2], [0.5, 0.2, 0.3]])
    pred = Prediction.from_modes(state[..., :2], prob, extras={"u": u, "state": state})
    got_u, got_state = controls_and_states(pred)
    assert torch.equal(got_u, torch.stack([u[0, 1], u[1, 0]])) and torch.equal(got_state, torch.stack([state[0, 1], state[1, 0]]))
    flat = Prediction(mean=state[:, 0, :, :2], extras={"u": u[:, 0], "state": state[:, 0]})
    assert controls_and_states(flat)[0] is flat.extras["u"]
    assert controls_and_states(Prediction(mean=flat.mean)) == (None, None)
