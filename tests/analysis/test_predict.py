"""predict_configs: held-out accuracy on a synthetic landscape with known truth, and bad input."""

import numpy as np
import pytest
from scipy.stats import spearmanr

from tactopt.analysis.csvio import RunsTable
from tactopt.analysis.designs import plackett_burman
from tactopt.analysis.landscape import SyntheticLandscape
from tactopt.analysis.predict import Prediction, PredictModel, predict_configs
from tactopt.configs import ConfigError, mask_to_config
from tactopt.errors import InputError

SEEDS = (0, 1, 2)


def _runs(land, X):
    names = [mask_to_config(m).name for m in X]
    y = [
        land.simulate(n, m, int(m.sum()), "block", s, n_epochs=100)["final_success"]
        for n, m in zip(names, X)
        for s in SEEDS
    ]
    Xr = np.repeat(X, len(SEEDS), axis=0)
    return RunsTable(Xr, np.array(y), (None,) * len(y), SEEDS * len(X), tuple(range(1, len(y) + 1)), ())


@pytest.fixture(scope="module")
def trained():
    land = SyntheticLandscape(seed=0)
    design = plackett_burman(24)
    rng = np.random.default_rng(7)
    seen = {m.tobytes() for m in design}
    held = np.array([m for m in rng.integers(0, 2, (120, 21)).astype(bool) if m.tobytes() not in seen][:100])
    return land, design, _runs(land, design), held, land.success(held, "block")


def _arrays(preds):
    return tuple(np.array([getattr(p, k) for p in preds]) for k in ("mean", "lo", "hi"))


def test_lasso_predicts_held_out_configurations(trained):
    land, _, runs, held, truth = trained
    preds = predict_configs(runs, [mask_to_config(m) for m in held], n_bootstrap=100)
    assert all(isinstance(p, Prediction) and p.model == "lasso" and not p.trained for p in preds)
    mean, lo, hi = _arrays(preds)
    # a constant predictor has no rank correlation and the training mean's error
    assert spearmanr(mean, truth)[0] > 0.8
    constant_mae = np.abs(runs.success.mean() - truth).mean()
    assert np.abs(mean - truth).mean() < 0.6 * constant_mae
    assert (lo <= mean).all() and (mean <= hi).all()
    assert ((lo <= truth) & (truth <= hi)).mean() > 0.75


def test_gp_interval_and_trained_flag(trained):
    _, design, runs, held, _ = trained
    configs = [mask_to_config(design[0]), mask_to_config(held[0])]
    preds = predict_configs(runs, configs, model="gp")
    assert [p.trained for p in preds] == [True, False]
    assert all(p.model == "gp" and 0 <= p.lo <= p.mean <= p.hi <= 1 for p in preds)


def test_same_from_a_csv_file(tmp_path, trained):
    _, _, runs, _, _ = trained
    f = tmp_path / "runs.csv"
    with f.open("w") as fh:
        fh.write("config,seed,success\n")
        for m, s, y in zip(runs.masks, runs.seeds, runs.success):
            fh.write(f'"{mask_to_config(m).name}",{s},{float(y)!r}\n')
    cfgs = ["A21", "A0", "A21[Thumb2,Ring2]"]
    assert predict_configs(f, cfgs, n_bootstrap=20) == predict_configs(runs, cfgs, n_bootstrap=20)
    assert [p.config for p in predict_configs(f, cfgs, n_bootstrap=20)] == cfgs


def test_bad_input(tmp_path, trained):
    _, _, runs, _, _ = trained
    with pytest.raises(ConfigError, match="Nope9"):
        predict_configs(runs, ["A21[Nope9]"])
    with pytest.raises(InputError, match="not a subset of A21"):
        predict_configs(runs, ["A92"])
    empty = tmp_path / "empty.csv"
    empty.write_text("config,success\n")
    with pytest.raises(InputError, match="no runs"):
        predict_configs(empty, ["A21"])
    with pytest.raises(InputError, match="unknown model"):
        predict_configs(runs, ["A21"], model="forest")
    with pytest.raises(InputError, match="no configuration"):
        predict_configs(runs, [])


def test_cli_model_choices_match_the_library():
    from tactopt.cli import PredictModelOpt

    assert {m.value for m in PredictModelOpt} == {m.value for m in PredictModel}
