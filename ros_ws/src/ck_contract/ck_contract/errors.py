"""Error types of the emulator: each carries a message a user can act on."""


class CkDriveError(Exception):
    """Base class: the CLI prints its message on one line and exits non-zero."""


class ParameterError(CkDriveError):
    """A parameter has a wrong name, type, sign or range, or the file cannot be read."""


class ScenarioError(CkDriveError):
    """An unknown scenario, or a scenario input (force table, trajectory) that is invalid."""


class LockstepTimeout(CkDriveError):
    """A node waited longer than the lockstep timeout for an input of the current step."""


class SimulationDiverged(CkDriveError):
    """A state became NaN, Inf or left its physical bound."""


class BagError(CkDriveError):
    """A bag cannot be written or read."""


class BagTruncated(BagError):
    """A bag ends before its summary and footer; what is complete may still be read."""
