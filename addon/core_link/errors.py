"""The core link's error, ``RunnerError``, in the core's one error family (``sdt_core.errors.SdtError``)."""

from __future__ import annotations

from sdt_core.errors import SdtError


class RunnerError(SdtError):
    """The core could not run or failed; the message is meant for the user."""
