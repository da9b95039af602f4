"""ckdrive from Python: ``import ckdrive``, then ``ckdrive.run("step")``. See docs/api.md.

:func:`run` a scenario and get a :class:`RunResult`; :func:`analyze` a bag into an
:class:`Analysis` (metrics, signals, a table with units in the column names); :func:`design`
checks; :func:`compare` bags; :func:`export` one as CSV or Parquet; :func:`study` runs a grid
or Monte Carlo study. A node of your own replaces
one of ours in ``run(..., executor="composed", nodes={"master": MyMaster})``: subclass
:class:`LockstepNode` (``ck_contract.wiring`` lists each role's inputs and outputs).
"""

from ck_analysis.api import Analysis, RunResult, analyze, compare, design, export, run, scenarios, study
from ck_analysis.compare import format_comparison
from ck_analysis.table import Table
from ck_contract.errors import BagError, CkDriveError, ParameterError, ScenarioError
from ck_contract.lockstep_node import LockstepNode, NodeFailure
from ck_drive.runner import RunFailed
from ck_drive.version import __version__

__all__ = [
    "Analysis", "BagError", "CkDriveError", "LockstepNode", "NodeFailure", "ParameterError", "RunFailed", "RunResult",
    "ScenarioError", "Table", "__version__", "analyze", "compare", "design", "export", "format_comparison", "run",
    "scenarios", "study",
]
