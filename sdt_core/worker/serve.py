"""``python -m sdt_core worker``: the core as a separate process, for a Blender without torch.

Two ways to run it (the messages are ``protocol.py``'s):

* ``worker REQUEST.json``, one-shot: the request in a file; JSON reply lines on stdout (progress, then the
  result or the error). Exits 0 on success, 2 on a user-facing error.
* ``worker --serve [--idle-exit SECONDS]``, warm: each line on stdin is a request object with an ``"id"``; each
  reply line carries that id, and a request ends with its ``result`` or ``error`` line. A failed request does not
  end the process; end of input, or ``SECONDS`` without a request, does. The add-on keeps one per session, so
  torch and the model load once, not once per take.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import traceback
from collections.abc import Callable, Iterable

from ..errors import SdtError
from .handlers import handle
from .protocol import Failure, Progress, Reply, Result, parse_request, read_request, reply_line

USAGE = "usage: python -m sdt_core worker REQUEST.json | --serve [--idle-exit SECONDS]"


def _emit(reply: Reply, request_id: int | None = None) -> None:
    sys.stdout.write(reply_line(reply, request_id))
    sys.stdout.flush()


def _reporter(request_id: int | None) -> Callable[[str, int, int], None]:
    """``progress(stage, done, total)`` that emits Progress lines tagged with ``request_id``."""
    return lambda stage, done, total: _emit(Progress(stage, done, total), request_id)


class _IdleExit:
    """Ends the process after ``seconds`` without a request (0: never); ``touch`` restarts the count."""

    def __init__(self, seconds: float) -> None:
        self.seconds = seconds
        self._timer: threading.Timer | None = None

    def touch(self, busy: bool) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if self.seconds > 0 and not busy:
            self._timer = threading.Timer(self.seconds, lambda: os._exit(0))
            self._timer.daemon = True
            self._timer.start()


def _answer(line: str) -> None:
    """Handle one request line of the ``--serve`` loop; every outcome is a reply line, never an exception.

    Only a line that is not JSON is a "bad request line"; a request with a wrong field is named by its field, and
    any other failure is the core's, whatever its type.
    """
    try:
        data = json.loads(line)
    except (ValueError, RecursionError) as exc:
        _emit(Failure(f"bad request line: not JSON ({str(exc)[:200]})"))
        return
    request_id = data.pop("id", None) if isinstance(data, dict) else None
    if not (request_id is None or isinstance(request_id, int)) or isinstance(request_id, bool):
        _emit(Failure(f"bad request line: 'id' must be an integer, got {type(request_id).__name__}"))
        return
    try:
        request = parse_request(data, f"request {request_id}")
        _emit(Result(str(handle(request, _reporter(request_id)))), request_id)
    except SdtError as exc:
        _emit(Failure(str(exc)), request_id)
    except Exception as exc:  # keep serving; the traceback goes to stderr for the crash report
        traceback.print_exc()
        _emit(Failure(f"the core failed: {type(exc).__name__}: {exc}"), request_id)


def serve(lines: Iterable[str] | None = None, idle_exit: float = 0.0) -> int:
    """Answer request lines (see the module docstring) until the input ends; returns 0."""
    idle = _IdleExit(idle_exit)
    idle.touch(busy=False)
    for line in lines if lines is not None else sys.stdin:
        if not line.strip():
            continue
        idle.touch(busy=True)
        _answer(line)
        idle.touch(busy=False)
    return 0


def run_once(path: str) -> int:
    """The one-shot worker: the request in the file at ``path``; 0 on success, 2 on a user-facing error."""
    try:
        out = handle(read_request(path), _reporter(None))
    except SdtError as exc:
        _emit(Failure(str(exc)))
        return 2
    _emit(Result(str(out)))
    return 0


def main(argv: list[str]) -> int:
    if argv[:1] == ["--serve"]:
        idle = 0.0
        if argv[1:2] == ["--idle-exit"] and len(argv) == 3 and argv[2].replace(".", "", 1).isdigit():
            idle = float(argv[2])
        elif len(argv) != 1:
            _emit(Failure("usage: python -m sdt_core worker --serve [--idle-exit SECONDS]"))
            return 2
        return serve(idle_exit=idle)
    if len(argv) != 1:
        _emit(Failure(USAGE))
        return 2
    return run_once(argv[0])
