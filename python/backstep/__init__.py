"""backstep: adaptive backstepping with tuning functions, the electro-hydraulic servo (EHSS)
application for Python.

``backstep.ehss.simulate`` runs one closed-loop simulation (the options, defaults and checks of
the ``ehss_sim`` command line), ``backstep.ehss.study`` and ``backstep.ehss.robustness`` the
studies, ``backstep.distributed.robustness`` the robustness draws on a Dask cluster. See
docs/python.md.
"""

from ._errors import InvalidArgument, SimulationError
from ._core import __version__
from . import ehss

__all__ = ["InvalidArgument", "SimulationError", "ehss", "__version__"]
