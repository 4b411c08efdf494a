"""addon/core_link/discovery.py: which Pythons are tried, errors that say what to fix, and the remembered answer."""

from __future__ import annotations

import pytest

from addon.core_link import discovery
from addon.core_link.errors import RunnerError
from sdt_core.errors import SdtError


@pytest.fixture
def fresh():
    """Discovery without the answers earlier tests left behind (and without leaving this test's)."""
    discovery.forget()
    yield
    discovery.forget()


def test_the_repository_venv_is_a_candidate():
    origins = [origin for origin, _ in discovery.python_candidates()]
    assert "the .venv beside the add-on" in origins
    assert discovery.python_candidates("/my/python")[0] == ("preferences", "/my/python")


def test_a_bad_preference_is_a_clear_error_in_the_one_family(fresh):
    with pytest.raises(RunnerError, match=r"/nonexistent/bin/python from preferences cannot run") as error:
        discovery.find_core_python("/nonexistent/bin/python")
    assert isinstance(error.value, SdtError)


def test_a_verified_python_is_not_checked_again_while_it_exists(fresh, tmp_path):
    """The ~1.5 s import check runs once; a Python that has gone is checked (and refused) again."""
    calls = tmp_path / "calls.log"
    python = tmp_path / "python"  # a 'core Python' that passes the import check and logs each run
    python.write_text(f'#!/bin/sh\necho "$@" >> "{calls}"\nexit 0\n')
    python.chmod(0o755)
    assert discovery.find_core_python(str(python)) == str(python)
    assert discovery.find_core_python(str(python)) == str(python)
    assert calls.read_text().splitlines() == [f"-c {discovery.CHECK}"]  # the second call used the answer
    python.unlink()
    with pytest.raises(RunnerError, match="preferences"):
        discovery.find_core_python(str(python))
