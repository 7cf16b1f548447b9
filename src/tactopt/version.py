"""The package's version, in a module of its own so that any layer can read it.

The store stamps each run spec with it and the report and pipeline results record it; they
import it from here rather than from the package root, which sits above them all.
"""

__version__ = "0.1.0"
