"""SIGINT (Ctrl-C) and SIGTERM: a run stops as interrupted, wherever the signal lands.

A signal can arrive anywhere: in the master's loop, inside an FMU call (a pythonfmu FMU runs
Python code inside ``fmi2DoStep``; an exception raised there becomes an ``fmi2Error`` status and
the text ``KeyboardInterrupt`` in its log), inside fmpy's logger callback (where an exception
is printed and dropped), while the results are written. So the handlers installed here do not
raise while FMUs are in use:

* :func:`installed` (``quadsim``'s ``main``) installs handlers for SIGINT and SIGTERM. Outside
  a :func:`deferred` section, SIGINT raises :class:`KeyboardInterrupt` and SIGTERM raises
  :class:`Terminated` at once (so a build, a check or a results write stops there; the atomic
  writer removes its temporary file).
* :func:`deferred` (around instantiating and running the FMUs): the first signal is only
  recorded (:attr:`State.pending`), with the component and time being simulated when it
  arrived (the master's ``where`` callback). The master looks at it once per macro step and
  stops at the end of the step with :class:`~quadsim.orchestrator.base.errors.RunInterrupted`,
  carrying the rows recorded so far; terminate/free run on every FMU as after any failure. A
  second signal raises at once (an FMU stuck in one call can still be stopped); whatever it
  breaks, the run is still reported as interrupted, because :attr:`State.received` says so.
* A SIGTERM asks for an end within a second: when the master has not acted on it after
  :data:`TERM_GRACE` seconds (a long step of a pythonfmu FMU, whose Python code runs the
  handlers), it is raised as a second signal would be. The C kernel stops before its next
  macro step on any signal (``cosim/loop.c``'s handlers, chained to these), and no FMU step
  takes more than ``components.base.MAX_INNER_STEPS`` inner intervals.

The process then exits normally (status 130 for SIGINT, 143 for SIGTERM: 128 + the signal
number, as a shell reports a process killed by it), so ``atexit`` removes the temporary folders
of the extracted FMUs and archives (:mod:`quadsim.orchestrator.ssp.extraction`).

Signal handlers can only be installed from the main thread; elsewhere (a sweep's worker
threads) these functions do nothing.
"""

from __future__ import annotations

import _thread
import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from quadsim.orchestrator.base.errors import Terminated

__all__ = ["EXIT_STATUS", "State", "TERM_GRACE", "Terminated", "acknowledge", "check_pending",
           "deferred", "exit_status", "handling", "installed", "raise_for", "signal_name", "state"]


#: the signals handled, with the exit status of a command they stop
EXIT_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}
#: seconds a deferred SIGTERM waits for the master before it is raised where the run is
TERM_GRACE = 0.5

_escalation: threading.Timer | None = None


@dataclass
class State:
    """What the handlers have seen.

    Attributes
    ----------
    received : int or None
        the last signal received since :func:`installed` (or the first :func:`deferred`)
    pending : int or None
        a signal received in a deferred section that the master has not acted on yet
    at : tuple of (str or None, float or None)
        (component, time) being simulated when ``pending`` arrived
    depth : int
        nesting depth of :func:`deferred`
    where : callable or None
        set by the running master: ``where() -> (component, time)``
    ending : bool
        a run is being reported as interrupted (its partial results written): a further
        signal is only recorded, so it cannot break that write
    """

    received: int | None = None
    pending: int | None = None
    at: tuple[str | None, float | None] = (None, None)
    depth: int = 0
    where: Callable[[], tuple[str | None, float | None]] | None = None
    ending: bool = False


state = State()


def signal_name(signum: int) -> str:
    """``SIGINT``, ``SIGTERM``."""
    return signal.Signals(signum).name


def exit_status(signum: int) -> int:
    """130 for SIGINT, 143 for SIGTERM (128 + the signal number)."""
    return EXIT_STATUS.get(signum, 128 + int(signum))


def raise_for(signum: int) -> None:
    """Raise what the signal means outside a deferred section."""
    if signum == signal.SIGTERM:
        raise Terminated()
    raise KeyboardInterrupt()


def _handler(signum: int, frame: Any) -> None:
    state.received = signum
    if state.ending:
        return
    if state.depth > 0 and state.pending is None:
        state.pending = signum
        try:
            state.at = state.where() if state.where is not None else (None, None)
        except Exception:  # noqa: BLE001 -- a signal handler must not raise its own error
            state.at = (None, None)
        if signum == signal.SIGTERM:
            _escalate_later(signum)
        return
    raise_for(signum)


def _escalate_later(signum: int) -> None:
    """Deliver ``signum`` again (it then raises) unless :func:`acknowledge` comes first."""
    global _escalation
    acknowledge()
    _escalation = threading.Timer(TERM_GRACE, _thread.interrupt_main, args=(signum,))
    _escalation.daemon = True
    _escalation.start()


def acknowledge() -> None:
    """The master acts on the pending signal (or the run is over): no escalation."""
    global _escalation
    timer, _escalation = _escalation, None
    if timer is not None:
        timer.cancel()


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _ours() -> bool:
    return signal.getsignal(signal.SIGINT) is _handler


@contextlib.contextmanager
def installed(final: bool = False) -> Iterator[State]:
    """Install the SIGINT and SIGTERM handlers for the body (the previous ones are restored
    after it); resets :data:`state`. ``final`` (the console script, whose process ends after
    the body): when a run was reported interrupted (:attr:`State.ending`), the signals are
    ignored from then on instead, so a late second Ctrl-C cannot turn the reported interrupt
    into a traceback or a kill."""
    if not _main_thread() or _ours():
        yield state
        return
    previous = {s: signal.getsignal(s) for s in EXIT_STATUS}
    state.received = state.pending = None
    state.at = (None, None)
    state.ending = False
    try:
        for s in EXIT_STATUS:
            signal.signal(s, _handler)
        yield state
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_IGN if final and state.ending else handler)


@contextlib.contextmanager
def deferred() -> Iterator[State]:
    """While FMUs are in use: the first signal is recorded, not raised (module docstring).

    Installs the handlers for the body when they are not installed yet (a run started from
    Python). On leaving, a signal still pending (it arrived where no master looked at it) is
    raised as :class:`KeyboardInterrupt` or :class:`Terminated`, unless the body is already
    leaving with an exception."""
    if not _main_thread():
        yield state
        return
    with contextlib.ExitStack() as stack:
        if not _ours():
            stack.enter_context(installed())
        if state.depth == 0:
            state.ending = False
        state.depth += 1
        try:
            yield state
        except BaseException:
            state.depth -= 1
            if state.depth == 0:
                acknowledge()
                state.pending = None
            raise
        state.depth -= 1
        if state.depth == 0:
            acknowledge()
        if state.depth == 0 and state.pending is not None:
            signum, state.pending = state.pending, None
            raise_for(signum)


def handling() -> bool:
    """True in the main thread while this module's handlers are installed (a C call that
    installs its own stop handlers, the kernel's, chains to them then)."""
    return _main_thread() and _ours()


def check_pending() -> None:
    """Raise a pending signal now (between FMU calls that are not macro steps: instantiating
    the slaves one after the other)."""
    if state.pending is not None:
        signum, state.pending = state.pending, None
        acknowledge()
        raise_for(signum)
