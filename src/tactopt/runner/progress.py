"""Progress of running jobs as data (:class:`JobStatus`) and one renderer for it (rich).

Executors call a :data:`ProgressCallback` with the status of every job of a batch whenever
something may have changed (about once a second, and at the end). The library never prints;
:class:`RichProgress` is the renderer the CLI uses, and any callable of the same shape works.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from tactopt.store import RunRecord, RunState, Store


@dataclass(frozen=True)
class JobStatus:
    """One job as the store sees it."""

    key: str
    task: str
    config: str
    seed: int
    budget: str
    state: RunState
    epochs_done: int
    epochs_total: int
    test_success: float | None
    """the last logged epoch's test success rate"""
    final_success: float | None = None
    error: str | None = None

    @property
    def label(self) -> str:
        return f"{self.task}/{self.config}/s{self.seed}"


ProgressCallback = Callable[[Sequence[JobStatus]], None]


def job_status(store: Store, rec: RunRecord) -> JobStatus:
    """The :class:`JobStatus` of a run from its record and its logged epochs."""
    eps = store.epochs(rec.key)
    budget = rec.spec.params.get("budget")
    total = int(budget.get("epochs", 0)) if isinstance(budget, dict) else 0
    last = eps[-1].get("test_success") if eps else None
    res = rec.result or {}
    err = rec.error.strip().splitlines()[-1] if rec.error else None
    return JobStatus(
        rec.key,
        rec.spec.task,
        rec.spec.config,
        rec.spec.seed,
        rec.spec.budget,
        rec.state,
        len(eps),
        total,
        last,
        res.get("final_success"),
        err,
    )


class RichProgress:
    """A live rich table, one row per job: state, epoch, test success. Use as a context manager.

    Where the output is not a terminal (a log file, a pipe, CI), a live table would only be
    drawn once, when it closes, so an hour of training would show nothing; there it prints
    one line per job each time the job's state or epoch count changes instead, on stderr
    (stdout stays for results).

    >>> with RichProgress() as show:                                 # doctest: +SKIP
    ...     run_specs(specs, store, progress=show)
    """

    def __init__(self, console=None, title: str = "tactopt runs"):
        self.console, self.title = console, title
        self._live = None
        self._lines = None  # the console of line mode, once entered where output is no terminal
        self._seen: dict[str, tuple] = {}

    def _line(self, j: JobStatus) -> str:
        test = "" if j.test_success is None else f", test success {j.test_success:.2f}"
        final = "" if j.final_success is None else f", final {j.final_success:.3f}"
        return f"{self.title}: {j.label} ({j.budget}) {j.state.value}, epoch {j.epochs_done}/{j.epochs_total}{test}{final}"

    def _table(self, jobs: Sequence[JobStatus]):
        from rich.table import Table

        t = Table(title=self.title, expand=False)
        for col in ("run", "budget", "state", "epoch", "test success", "final"):
            t.add_column(col)
        style = {RunState.COMPLETE: "green", RunState.FAILED: "red", RunState.RUNNING: "yellow"}
        for j in jobs:
            t.add_row(
                j.label,
                j.budget,
                f"[{style.get(j.state, '')}]{j.state.value}",
                f"{j.epochs_done}/{j.epochs_total}",
                "" if j.test_success is None else f"{j.test_success:.2f}",
                "" if j.final_success is None else f"{j.final_success:.3f}",
            )
        return t

    def __enter__(self):
        from rich.console import Console
        from rich.live import Live

        console = self.console if self.console is not None else Console()
        if not console.is_terminal:
            self._lines = self.console if self.console is not None else Console(stderr=True)
            return self
        self._live = Live(self._table([]), console=self.console, refresh_per_second=2, transient=False)
        self._live.__enter__()
        return self

    def __exit__(self, *exc):
        if self._live is not None:
            self._live.__exit__(*exc)
        self._live = self._lines = None

    def __call__(self, jobs: Sequence[JobStatus]) -> None:
        if self._live is None and self._lines is None:  # used without `with`: start on first call
            self.__enter__()
        if self._lines is not None:
            for j in jobs:
                now = (j.state, j.epochs_done)
                if self._seen.get(j.key) != now:
                    self._seen[j.key] = now
                    self._lines.print(self._line(j), highlight=False, soft_wrap=True)
            return
        self._live.update(self._table(jobs))
