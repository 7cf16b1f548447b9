"""tactopt: which touch sensors does a tactile robot hand need, and how many?"""

__version__ = "0.1.0"


def load_policy(run, store=None):
    """A trained run's policy with SB3's ``predict(obs_dict, deterministic=True)``.

    ``run``: a run key (or a unique prefix of one) in ``store`` (default
    ``results/tactopt.db``), a ``policy.pt`` / ``checkpoint.pt`` file, or a run's folder.
    See :func:`tactopt.training.policy.load_policy`.
    """
    # imported here: ``import tactopt`` stays light (the CLI imports it for every command)
    from tactopt.training.policy import load_policy as _load_policy

    return _load_policy(run, store=store)
