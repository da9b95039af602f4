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


def raised_at(exc: BaseException) -> str:
    """Where ``exc`` was raised: ``FILE:LINE in FUNCTION`` of the innermost frame of its
    traceback (``"no traceback"`` when it has none), for a one-line error about a defect."""
    import traceback

    frames = traceback.extract_tb(exc.__traceback__)
    if not frames:
        return "no traceback"
    last = frames[-1]
    return f"{last.filename}:{last.lineno} in {last.name}"
