"""``ckdrive analyze`` on a real bag cut short or with damaged bytes: it analyses what is complete
and says the bag is truncated, or refuses on one ``error:`` line; it never shows a traceback."""

from __future__ import annotations

import io
import struct
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ck_analysis.cli import main

BOUNDED = settings(max_examples=40, deadline=None)
FOOTER = struct.Struct("<BQQQI8s")  # opcode, length, summary start, summary offset start, summary CRC, magic


def analyze(path: Path) -> tuple[int, str, str]:
    """Exit code, stdout and stderr of ``ckdrive analyze path``."""
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(["analyze", str(path)])
    return code, out.getvalue(), err.getvalue()


def without_bag_line(summary: str) -> str:
    """The summary without its first line (the bag's path)."""
    return summary.split("\n", 1)[1]


@dataclass(frozen=True)
class Recording:
    """A complete bag's bytes, its summary (without the bag line) and where damaged copies go."""

    data: bytes = field(repr=False)
    summary: str = field(repr=False)
    damaged_path: Path


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recording:
    """A complete 'step' run recorded with the direct executor."""
    folder = tmp_path_factory.mktemp("damaged")
    bag = folder / "step.mcap"
    assert main(["run", "step", "--executor", "direct", "--bag", str(bag), "--no-progress"]) == 0
    code, out, err = analyze(bag)
    assert code == 0, err
    assert "TRUNCATED" not in out
    return Recording(bag.read_bytes(), without_bag_line(out), folder / "damaged.mcap")


def check_damaged(recording: Recording, data: bytes) -> tuple[int, str]:
    """Analyse ``data`` as a bag: exit 0 with a summary marked truncated, or one error line."""
    recording.damaged_path.write_bytes(data)
    code, out, err = analyze(recording.damaged_path)
    assert "Traceback" not in out + err
    if code == 0:
        assert "TRUNCATED" in out, out
    else:
        assert err.startswith("error: ") and err.count("\n") == 1, err
        assert out == ""
    return code, out


@BOUNDED
@given(st.data())
def test_a_bag_cut_anywhere_is_analysed_as_truncated_or_refused(recorded: Recording, data: st.DataObject) -> None:
    cut = data.draw(st.integers(0, len(recorded.data) - 1), label="cut at byte")
    check_damaged(recorded, recorded.data[:cut])


@BOUNDED
@given(st.data())
def test_a_bag_with_a_flipped_byte_is_analysed_or_refused(recorded: Recording, data: st.DataObject) -> None:
    damaged = bytearray(recorded.data)
    damaged[data.draw(st.integers(0, len(damaged) - 1), label="byte")] ^= data.draw(st.integers(1, 255), label="mask")
    check_damaged(recorded, bytes(damaged))


def test_a_bag_cut_at_its_summary_keeps_every_step(recorded: Recording) -> None:
    summary_start = FOOTER.unpack_from(recorded.data, len(recorded.data) - FOOTER.size)[2]
    code, out = check_damaged(recorded, recorded.data[:summary_start])
    assert code == 0 and "TRUNCATED" in out
    assert recorded.summary.splitlines()[0] in out, "the identity line, with every step"
