"""Former home of the episode metrics, kept so that ``from highway_lc_hrl.metrics import ...`` works.

Everything lives in :mod:`highway_lc_hrl.evaluation` now (one module per layer); this module
re-exports its public names unchanged.
"""

from highway_lc_hrl.evaluation import *  # noqa: F403
from highway_lc_hrl.evaluation import __all__ as __all__
