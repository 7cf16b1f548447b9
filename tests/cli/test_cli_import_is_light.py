"""`tactopt --help` stays fast: importing the CLI loads none of the heavy packages.

The CLI prints through :mod:`tactopt.report.text`; the ``tactopt.report`` package loads its
names lazily (PEP 562), so importing the presenters does not pull in the plotting stack, and
the commands import the library's heavy modules only when they run.
"""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("torch", "numpy", "pandas", "matplotlib", "plotly", "mujoco", "gymnasium", "sklearn", "scipy")


def test_importing_the_cli_loads_nothing_heavy():
    code = (
        "import sys, tactopt.cli, tactopt.report.text\n"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "", f"heavy modules loaded by `import tactopt.cli`: {out.stdout.strip()}"


def test_the_report_package_still_gives_its_names():
    code = (
        "import sys, tactopt.report as r\n"
        "assert 'tactopt.report.plots' not in sys.modules\n"
        "assert callable(r.build_report) and callable(r.plot_hand)\n"
        "assert 'tactopt.report.plots' in sys.modules\n"
        "try:\n    r.nope\nexcept AttributeError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "has no attribute 'nope'" in out.stdout
