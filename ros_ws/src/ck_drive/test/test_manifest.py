"""package.xml and setup.py declare what this package's code imports; its executables resolve."""

from pathlib import Path

from ck_contract.manifest import check_package


def test_the_manifest_declares_the_code() -> None:
    assert check_package(Path(__file__).resolve().parents[1]) == []
