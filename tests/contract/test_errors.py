"""ck_contract.errors.raised_at: where a defect was raised, for its one-line error."""

from __future__ import annotations

from ck_contract.errors import raised_at


def _divides_by_zero() -> int:
    return 1 // 0


def test_the_innermost_frame_is_named_with_its_file_and_line() -> None:
    line = _divides_by_zero.__code__.co_firstlineno + 1
    try:
        _divides_by_zero()
    except ZeroDivisionError as exc:
        assert raised_at(exc) == f"{__file__}:{line} in _divides_by_zero"
    else:
        raise AssertionError("no exception")


def test_an_exception_never_raised_has_no_traceback() -> None:
    assert raised_at(ValueError("made, not raised")) == "no traceback"
