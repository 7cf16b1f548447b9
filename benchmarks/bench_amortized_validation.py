"""Amortized estimates against retrained runs on the real env (issue 13 item 5), from a store.

Run from the repository root::

    .venv/bin/python benchmarks/bench_amortized_validation.py --store /path/cond.db
    # writes benchmarks/results/amortized_validation.json

The store holds (a) configuration-conditioned runs (``tactopt train --conditioned``, as
``bench_conditioned.py train`` makes them) with the amortized evaluations of configurations
from them, and (b) ordinary retrained runs of some of those configurations, trained by e.g.
``tactopt train --task block-rotate-z --config A21 --seed 0 --budget quick --env-procs 1``
into the same store. This script trains nothing: it pairs every retrained configuration
with the amortized estimates of the same configuration (one per conditioned source run) and
reports per configuration the retrained success (over its 50 x 10 evaluation episodes), each
amortized estimate with its standard error, their gap, and, over the configurations, the mean
absolute gap and the Spearman correlation (only from 3 configurations on; with fewer it says
so). Retrained runs still training are listed with their epochs so far and enter no figure;
so are retrained configurations with no amortized estimate (A92, not a subset of A21).

What each side measures: a retrained run is the paper's protocol (a policy trained with
exactly those channels); an amortized estimate is what having those channels gains one
policy trained for every subset of A21. The gap mixes their difference in kind (learning
effects a conditioned policy cannot show) with seed noise of both.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _meta  # noqa: E402  (benchmarks/ is not a package)

from tactopt.store import RunState, open_store  # noqa: E402


def _se(values) -> float:
    v = np.asarray(values, float)
    return float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else float("nan")


def collect(store, task: str, budget: str) -> dict:
    """Retrained and amortized results per configuration, from ``store``."""
    retrained, running, amortized, sources = {}, {}, {}, {}
    for r in store.runs(task=task, budget=budget):
        spec, params = r.spec, r.spec.params or {}
        if spec.evaluator == "rl" and "conditioning" in params:
            if r.state == RunState.COMPLETE:
                sources[r.key] = {"seed": spec.seed, "final_success": r.result["final_success"]}
            continue
        if spec.evaluator == "rl":
            if r.state == RunState.COMPLETE:
                # final success: the mean of the evaluation epochs' success rates (each over
                # eval_episodes episodes); its SE from the spread of those epoch means
                retrained.setdefault(spec.config, []).append(
                    {
                        "key": r.key,
                        "seed": spec.seed,
                        "success": r.result["final_success"],
                        "se": _se(r.result["eval_successes"]),
                        "wall_time_s": r.result.get("wall_time_s"),
                    }
                )
            else:
                ep = store.epochs(r.key)
                running.setdefault(spec.config, []).append(
                    {"key": r.key, "seed": spec.seed, "state": str(r.state.value), "epochs_done": len(ep)}
                )
        elif spec.evaluator == "amortized" and r.state == RunState.COMPLETE:
            amortized.setdefault(spec.config, []).append(
                {
                    "key": r.key,
                    "source_key": params["source_key"],
                    "episodes": r.result["episodes"],
                    "success": r.result["final_success"],
                    "se": r.result["stderr"],
                }
            )
    for rows in amortized.values():
        for a in rows:
            a["source_seed"] = sources.get(a["source_key"], {}).get("seed")
    return {"retrained": retrained, "running": running, "amortized": amortized, "sources": sources}


def compare(data: dict) -> dict:
    """Retrained against amortized, per configuration with both; the rest listed apart.

    A retrained configuration with no amortized estimate (A92: not a subset of the
    conditioned base A21, so only retraining answers it) enters no figure and is listed under
    ``retrained_only`` with its mean.
    """
    per_config, gaps, only = {}, [], {}
    pairs_r, pairs_a = [], []
    for config, rows in sorted(data["retrained"].items()):
        am = data["amortized"].get(config, [])
        if not am:
            only[config] = {"retrained": rows, "retrained_mean": float(np.mean([x["success"] for x in rows]))}
            continue
        r_mean = float(np.mean([x["success"] for x in rows]))
        a_mean = float(np.mean([x["success"] for x in am]))
        per_config[config] = {
            "retrained": rows,
            "retrained_mean": r_mean,
            "amortized": am,
            "amortized_mean": a_mean,
            "gap_amortized_minus_retrained": a_mean - r_mean,
        }
        gaps.append(abs(a_mean - r_mean))
        pairs_r.append(r_mean)
        pairs_a.append(a_mean)
    out = {"per_config": per_config, "n_configs": len(per_config), "retrained_only": only}
    if gaps:
        out["mean_absolute_gap"] = float(np.mean(gaps))
    if len(per_config) >= 3:
        out["spearman"] = float(stats.spearmanr(pairs_r, pairs_a).statistic)
    else:
        out["spearman"] = None
        out["spearman_note"] = f"needs at least 3 paired configurations; {len(per_config)} here"
    return out


def seed_noise(retrained: dict) -> dict:
    """Per configuration retrained with two or more seeds: how far the seeds' final successes
    spread, against what each run's own evaluation noise would explain.

    ``retrained``: configuration -> rows with ``seed``, ``success`` and ``se`` (the standard
    error of that run's final success over its evaluation epochs, :func:`collect`). Reported:
    the seeds, their successes, their mean and sample standard deviation (ddof 1), the root
    mean square of the runs' own standard errors, and the ratio of the two: near 1 when the
    seeds differ by no more than evaluation noise, above it when training itself varies.
    """
    out = {}
    for config, rows in sorted(retrained.items()):
        if len(rows) < 2:
            continue
        x = np.array([r["success"] for r in rows], float)
        within = float(np.sqrt(np.mean([r["se"] ** 2 for r in rows])))
        sd = float(x.std(ddof=1))
        out[config] = {
            "seeds": [r["seed"] for r in rows],
            "successes": x.tolist(),
            "mean": float(x.mean()),
            "sd_between_seeds": sd,
            "rms_within_run_se": within,
            "ratio_between_over_within": sd / within if within > 0 else None,
        }
    return out


def two_way_signal(s: np.ndarray) -> dict:
    """Two-way analysis of variance of a configurations x episodes table of successes.

    Each configuration's success on episode i is its own mean + the episode's shared effect +
    its own noise; see :func:`between_config_signal` for what each returned field is.
    """
    k, n = s.shape
    m_c, m_e, grand = s.mean(1), s.mean(0), s.mean()
    resid = s - m_c[:, None] - m_e[None, :] + grand
    df_c, df_r = k - 1, (k - 1) * (n - 1)
    sigma2 = float((resid**2).sum() / df_r)  # each configuration's own per-episode noise
    obs_var = float(m_c.var(ddof=1))
    noise_var = sigma2 / n
    true_var = obs_var - noise_var
    f = obs_var / noise_var if noise_var > 0 else float("inf")
    row = {
        "n_configs": k,
        "episodes": n,
        "observed_variance_of_success_rates": obs_var,
        "noise_variance_sigma2_over_n": noise_var,
        "estimated_true_variance": true_var,
        "estimated_true_sd": math.sqrt(true_var) if true_var > 0 else 0.0,
        "f_statistic": f,
        "f_df": [df_c, df_r],
        "p_value_all_equal": float(stats.f.sf(f, df_c, df_r)),
    }
    # one-sided 95 % upper bound of the true variance (random-effects model: F / F_obs
    # follows F(df_c, df_r) scaled by noise / (noise + true variance))
    upper = max(0.0, noise_var * (f / stats.f.ppf(0.05, df_c, df_r) - 1.0))
    row["true_sd_upper_95"] = math.sqrt(upper)
    if true_var > 0:
        row["episodes_for_noise_equal_to_signal_extrapolated"] = math.ceil(sigma2 / true_var)
    else:
        row["episodes_for_noise_equal_to_signal_extrapolated"] = None
        row["note"] = "no difference between configurations detectable at these episodes"
    # even at the upper bound: where noise would only equal the signal (extrapolated)
    row["episodes_for_noise_equal_to_upper_signal_extrapolated"] = (
        math.ceil(sigma2 / upper) if upper > 0 else None
    )
    return row


def amortized_tables(store, task: str, budget: str) -> dict[str, tuple[tuple[int, int], dict]]:
    """Per conditioned source run: ``((episode_seed, episodes), {config: per-episode successes})``.

    The amortized evaluations of one source on the same episodes (same episode seed and
    count); where a source has several such groups, the one with the most configurations.
    """
    tables: dict[str, dict] = {}
    for r in store.runs(task=task, budget=budget):
        if r.spec.evaluator != "amortized" or r.state != RunState.COMPLETE:
            continue
        res = r.result
        group = tables.setdefault(res["source_key"], {}).setdefault(
            (int(res["episode_seed"]), int(res["episodes"])), {}
        )
        group[r.spec.config] = np.asarray(res["successes"], float)
    return {src: max(groups.items(), key=lambda kv: len(kv[1])) for src, groups in tables.items()}


def between_config_signal(store, task: str, budget: str) -> dict:
    """Whether one conditioned run's amortized estimates differ between configurations at all.

    Per conditioned source run, the configurations evaluated on the same episodes (same episode
    seed and count) form a configurations x episodes table of 0/1 successes. A two-way analysis
    of variance without replication (written out here: SciPy has none, and the
    project does not depend on statsmodels) splits it into the configuration effect, the
    episode effect (shared by every configuration: common random numbers) and the residual,
    each configuration's own episode noise. Reported: the observed variance of the
    configurations' success rates, the part of it the residual noise explains (sigma^2 / N),
    their difference (the estimated variance of the true success rates; <= 0 means no
    difference is detectable), the F test of "every configuration has the same success" (an
    approximation for 0/1 outcomes), a one-sided 95 % upper bound of the true standard
    deviation, and the episodes per configuration at which noise and signal variance would be
    equal, at the estimate (where it is positive) and at the upper bound (**extrapolated** from
    this table, not measured). Between two sources, the Spearman
    correlation of the shared configurations' success rates (the ranking's reproducibility
    across conditioned runs).
    """
    out: dict = {"per_source": {}}
    means_by_source: dict[str, dict[str, float]] = {}
    for source, ((seed, _), table) in sorted(amortized_tables(store, task, budget).items()):
        configs = sorted(table)
        k = len(configs)
        if k < 3:
            out["per_source"][source] = {"n_configs": k, "note": "needs at least 3 configurations"}
            continue
        row = {**two_way_signal(np.stack([table[c] for c in configs])), "episode_seed": seed}
        out["per_source"][source] = row
        means_by_source[source] = {c: float(table[c].mean()) for c in configs}
    sources = sorted(means_by_source)
    if len(sources) >= 2:
        n_shared, rho = shared_spearman(means_by_source[sources[0]], means_by_source[sources[1]])
        out["between_sources"] = {
            "sources": sources[:2],
            "n_shared_configs": n_shared,
            "spearman_success_rates": rho,
        }
    return out


def shared_spearman(a: dict[str, float], b: dict[str, float]) -> tuple[int, float | None]:
    """Configurations ``a`` and ``b`` share, and the Spearman correlation of their values there.

    ``None`` with fewer than 3 shared configurations.
    """
    shared = sorted(set(a) & set(b))
    if len(shared) < 3:
        return len(shared), None
    return len(shared), float(stats.spearmanr([a[c] for c in shared], [b[c] for c in shared]).statistic)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--store", required=True, help="store with conditioned, amortized and retrained runs")
    ap.add_argument("--task", default="block-rotate-z")
    ap.add_argument("--budget", default="quick")
    ap.add_argument("--out", default="benchmarks/results/amortized_validation.json")
    a = ap.parse_args(argv)
    if not Path(a.store).is_file():
        ap.exit(2, f"error: --store {a.store!r} does not exist\n")
    res = {"benchmark": "amortized estimates vs retrained runs (issue 13 item 5)", **_meta.header()}
    res["loadavg_before"] = _meta.loadavg()
    store = open_store(a.store, readonly=True)
    data = collect(store, a.task, a.budget)
    res.update(task=a.task, budget=a.budget, conditioned_sources=data["sources"])
    res["comparison"] = compare(data)
    res["seed_noise"] = seed_noise(data["retrained"])
    res["between_config_signal"] = between_config_signal(store, a.task, a.budget)
    res["still_training"] = data["running"]
    res["loadavg_after"] = _meta.loadavg()
    _meta.write_json(a.out, res)
    for config, row in res["comparison"]["per_config"].items():
        am = ", ".join(
            f"{x['success']:.3f}+-{x['se']:.3f} (source seed {x['source_seed']})" for x in row["amortized"]
        )
        print(f"{config}: retrained {row['retrained_mean']:.3f}; amortized {am}")
    for config, row in res["comparison"]["retrained_only"].items():
        print(
            f"{config}: retrained {row['retrained_mean']:.3f}; no amortized estimate (not a subset of the base)"
        )
    for config, row in res["seed_noise"].items():
        print(
            f"{config}: {len(row['seeds'])} seeds {', '.join(f'{v:.3f}' for v in row['successes'])}: "
            f"SD {row['sd_between_seeds']:.3f} between seeds, {row['rms_within_run_se']:.3f} within a run"
        )
    for config, rows in data["running"].items():
        print(f"{config}: still training ({', '.join(str(r['epochs_done']) for r in rows)} epochs done)")
    for source, row in res["between_config_signal"]["per_source"].items():
        if "f_statistic" in row:
            print(
                f"source {source}: {row['n_configs']} configurations x {row['episodes']} episodes: variance of "
                f"success rates {row['observed_variance_of_success_rates']:.5f}, of which noise "
                f"{row['noise_variance_sigma2_over_n']:.5f}; F = {row['f_statistic']:.2f}, "
                f"p(all equal) = {row['p_value_all_equal']:.3f}; true SD <= {row['true_sd_upper_95']:.4f} (95 %)"
            )
    print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
