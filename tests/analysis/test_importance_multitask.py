"""Multi-task importance (issue 14 item 5): shared effects, per-task offsets, pooled ranking."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import spearmanr
from sklearn.linear_model import Lasso

from tactopt.analysis.asktell import multitask_importance_from_csv
from tactopt.analysis.designs import plackett_burman
from tactopt.analysis.importance import MultiTaskImportance
from tactopt.cli import main
from tactopt.configs import A21_CHANNELS, N_A21
from tactopt.errors import InputError

TRUE_B = np.zeros(N_A21)
TRUE_B[[0, 3, 7, 12, 18]] = [0.06, 0.045, 0.03, 0.05, 0.025]
TRUE_B[[5, 9, 15]] = [-0.04, -0.03, -0.02]
OFFSETS = {"block": 0.2, "egg": 0.55, "pen": 0.15}


def _data(scale=None, noise=0.005, n_seeds=3, seed=0, skew=False):
    """Rows of three tasks with known shared effects (times ``scale[task]``) and offsets.

    ``skew``: each task measures channel 0 at a different rate (the easy task mostly with
    it), so a model without per-task offsets would credit channel 0 with the offsets' gap.
    """
    rng = np.random.default_rng(seed)
    X, y, tasks = [], [], []
    for k, (task, off) in enumerate(OFFSETS.items()):
        D = np.vstack([plackett_burman(24, foldover=False), rng.integers(0, 2, (16, N_A21)).astype(bool)])
        if skew:
            D[:, 0] = rng.random(len(D)) < (0.15, 0.9, 0.5)[k]
        b = TRUE_B * (1.0 if scale is None else scale[task])
        for x in D.astype(float):
            for _ in range(n_seeds):
                X.append(x)
                y.append(off + x @ b + rng.normal(0, noise))
                tasks.append(task)
    return np.array(X), np.array(y), tasks


def test_shared_fit_recovers_the_shared_effects_and_offsets():
    X, y, tasks = _data()
    m = MultiTaskImportance(mode="shared", n_bootstrap=50, random_state=0).fit(X, y, tasks)
    assert m.tasks_ == sorted(OFFSETS)
    assert np.abs(m.coef_ - TRUE_B).max() < 0.006
    for t, off in OFFSETS.items():
        assert m.offsets_[t] == pytest.approx(off, abs=0.01)
    assert set(np.flatnonzero(m.partition_ == "beneficial")) == set(np.flatnonzero(TRUE_B > 0))
    assert set(np.flatnonzero(m.partition_ == "detrimental")) == set(np.flatnonzero(TRUE_B < 0))
    # the intervals are narrow (3 seeds of noise 0.005 per configuration) and redundant
    # channels' include 0
    assert (m.ci_[:, 1] - m.ci_[:, 0] < 0.01).all()
    assert ((m.ci_[TRUE_B == 0, 0] <= 0) & (m.ci_[TRUE_B == 0, 1] >= 0)).all()
    pred = m.predict(X[:3], tasks[:3])
    assert np.allclose(pred, OFFSETS[tasks[0]] + X[:3] @ TRUE_B, atol=0.02)


def test_per_task_offsets_do_not_leak_into_effects():
    X, y, tasks = _data(skew=True)
    m = MultiTaskImportance(mode="shared", n_bootstrap=0).fit(X, y, tasks)
    assert abs(m.coef_[0] - TRUE_B[0]) < 0.006
    # the same data in one model with a single intercept does credit channel 0 with the gap
    naive = Lasso(alpha=0.001).fit(X, y).coef_
    assert abs(naive[0] - TRUE_B[0]) > 0.05
    # shifting one task by a constant moves its offset only
    y2 = y + 0.2 * (np.array(tasks) == "pen")
    m2 = MultiTaskImportance(mode="shared", n_bootstrap=0).fit(X, y2, tasks)
    assert np.allclose(m2.coef_, m.coef_, atol=1e-4)
    assert m2.offsets_["pen"] == pytest.approx(m.offsets_["pen"] + 0.2, abs=1e-4)
    assert m2.offsets_["egg"] == pytest.approx(m.offsets_["egg"], abs=1e-4)


def test_per_task_mode_fits_each_task_and_pools_a_scale_free_ranking():
    scale = {"block": 1.0, "egg": 0.6, "pen": 0.4}
    X, y, tasks = _data(scale=scale)
    m = MultiTaskImportance(mode="per-task", n_bootstrap=20, random_state=1).fit(X, y, tasks)
    for i, t in enumerate(m.tasks_):
        # within the Lasso's shrinkage (alpha / var(x) = 0.004 per coefficient, more where
        # the 40 configurations are correlated); pooling the tasks' scales would be 0.025 off
        assert np.abs(m.task_coef_[i] - scale[t] * TRUE_B).max() < 0.012
        assert m.offsets_[t] == pytest.approx(OFFSETS[t], abs=0.01)
    # the pooled score is the mean normalized coefficient (each task's top channel at 1)
    assert np.allclose(m.coef_, np.mean([c / c.max() for c in m.task_coef_], axis=0))
    assert m.ranking_[0] == np.argmax(TRUE_B) and m.coef_.max() == pytest.approx(1.0)
    assert spearmanr(m.coef_, TRUE_B)[0] > 0.9
    assert (np.sign(m.coef_[TRUE_B != 0]) == np.sign(TRUE_B[TRUE_B != 0])).all()
    ch = m.channels()
    assert set(ch[0]["per_task"]) == set(OFFSETS)
    # each task's fit is the single-task Lasso of Eq. (4) on its own configuration means
    sel = np.array(tasks) == "egg"
    Xe, ye = X[sel].reshape(-1, 3, N_A21)[:, 0], y[sel].reshape(-1, 3).mean(1)
    ref = Lasso(alpha=0.001).fit(Xe, ye).coef_
    assert np.allclose(m.task_coef_[m.tasks_.index("egg")], ref, atol=1e-6)


def test_bad_input_is_refused():
    X, y, tasks = _data(n_seeds=1)
    with pytest.raises(ValueError, match="mode"):
        MultiTaskImportance(mode="pooled").fit(X, y, tasks)
    tasks[4] = None
    with pytest.raises(ValueError, match="task"):
        MultiTaskImportance().fit(X, y, tasks)


def _write_csv(path, X, y, tasks, drop_task_row=None):
    lines = ["config,success,task,seed"]
    for i, (x, v, t) in enumerate(zip(X, y, tasks)):
        mask = "".join("1" if b else "0" for b in x)
        lines.append(f"{mask},{min(max(v, 0.0), 1.0):.6f},{'' if i == drop_task_row else t},{i % 3}")
    path.write_text("\n".join(lines) + "\n")


def test_from_csv_and_cli(tmp_path, capsys):
    X, y, tasks = _data(skew=True)
    p = tmp_path / "runs.csv"
    _write_csv(p, X, y, tasks)
    res = multitask_importance_from_csv(p, mode="shared", n_bootstrap=0)
    assert res["tasks"] == sorted(OFFSETS) and set(res["groups"]) == {"D1", "D2", "D3", "D4", "D5", "D6"}
    assert res["group_configs"]["D6"].startswith("A21[") and A21_CHANNELS[5] in res["groups"]["D6"]
    coef = {c["name"]: c["coef"] for c in res["channels"]}
    assert coef[A21_CHANNELS[0]] == pytest.approx(TRUE_B[0], abs=0.006)
    assert res["ranking"][0] == A21_CHANNELS[0]
    rc = main(["importance", "--runs", str(p), "--multi-task", "per-task", "--n-bootstrap", "5"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["mode"] == "per-task" and "per_task" in out["channels"][0]
    assert out["ranking"][0] == A21_CHANNELS[0]
    # the default stays the paper's single-task analysis: several tasks need --task
    rc = main(["importance", "--runs", str(p), "--n-bootstrap", "0"])
    err = capsys.readouterr().err
    assert rc == 2 and "several tasks" in err


def test_cli_bad_multi_task_input(tmp_path, capsys):
    X, y, tasks = _data(n_seeds=1)
    p = tmp_path / "runs.csv"
    _write_csv(p, X, y, tasks, drop_task_row=6)
    before = sorted(tmp_path.iterdir())
    rc = main(["importance", "--runs", str(p), "--multi-task", "shared"])
    cap = capsys.readouterr()
    assert rc == 2 and cap.out == ""
    errs = [ln for ln in cap.err.splitlines() if ln.startswith("error:")]
    assert len(errs) == 1 and "row 7 has no task" in errs[0] and "Traceback" not in cap.err
    assert sorted(tmp_path.iterdir()) == before
    rc = main(["importance", "--runs", str(p), "--multi-task", "pooled"])
    assert rc == 2 and "pooled" in capsys.readouterr().err
    with pytest.raises(InputError, match="no task"):
        multitask_importance_from_csv(p)


@pytest.mark.parametrize("mode", ["shared", "per-task"])
def test_one_seed_csv_is_classified_by_the_posterior(tmp_path, capsys, mode):
    # As the single-task analysis: with one seed per (task, configuration) the bootstrap can
    # only resample configurations, so the classes come from the least-squares posterior of
    # the same model (shared effects plus offsets, or the mean of the tasks' effects).
    scale = {"block": 1.0, "egg": 0.8, "pen": 0.7}
    X, y, tasks = _data(scale=scale, n_seeds=1, noise=0.003)
    p = tmp_path / "runs.csv"
    _write_csv(p, X, y, tasks)
    rc = main(["importance", "--runs", str(p), "--multi-task", mode, "--n-bootstrap", "20"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["classify"] == "posterior"
    cls = np.array([c["class"] for c in out["channels"]])
    assert set(np.flatnonzero(cls == "beneficial")) == set(np.flatnonzero(TRUE_B > 0))
    assert set(np.flatnonzero(cls == "detrimental")) == set(np.flatnonzero(TRUE_B < 0))
    # repeats keep the seed bootstrap, and the result names it
    X, y, tasks = _data(scale=scale, n_seeds=2)
    _write_csv(p, X, y, tasks)
    assert multitask_importance_from_csv(p, mode=mode, n_bootstrap=5)["classify"] == "interval"


def test_posterior_effects_are_those_of_the_multi_task_model():
    # shared: least squares with a dummy per task; per-task: the mean of the tasks' own
    # least-squares effects (each task fitted alone gives the same b_t), with the pooled
    # residual degrees of freedom
    from tactopt.analysis.strategies import ols_effects

    scale = {"block": 1.0, "egg": 0.6, "pen": 0.4}
    X, y, tasks = _data(scale=scale, n_seeds=1, noise=0.003)
    t = np.array(tasks)
    m = MultiTaskImportance(mode="per-task", n_bootstrap=0, classify="posterior").fit(X, y, tasks)
    D = m._posterior_design(X, np.unique(t, return_inverse=True)[1])
    eff = ols_effects(D, y)
    per_task = [ols_effects(X[t == name], y[t == name])["coef"] for name in m.tasks_]
    assert np.allclose(eff["coef"][:N_A21], np.mean(per_task, axis=0), atol=1e-6)
    assert eff["df"] == len(X) - len(m.tasks_) * (N_A21 + 1) and m.partition_rule_ == "posterior"
    m = MultiTaskImportance(mode="shared", n_bootstrap=0, classify="posterior").fit(X, y, tasks)
    assert m._posterior_design(X, np.unique(t, return_inverse=True)[1]).shape[1] == N_A21 + 2
