"""Ctrl-C on the command line: ``isasim: interrupted`` on stderr and exit code 130, never a traceback.

Why not the default ``KeyboardInterrupt``: a SIGINT that arrives while a compiled (numba,
``nogil``) loop runs stays pending until the loop returns; numba then boxes each returned
array by calling a Python function (``numba.core.serialize._numba_unpickle``, the array's
type), the pending signal is raised inside that call, and numba does not check the
failure: the ``SystemError`` ("returned a result with an exception set") or, with the
four arrays the loop returns, a NULL type in the result tuple and a segmentation fault.
The same happens while numba loads a cached kernel.  A loop that returns a float is not
affected, which is why a minimal numba loop interrupts cleanly.

So :func:`guard` (used by :func:`isasim.cli.main`) replaces the SIGINT handler by one that
never raises into the code it interrupts: it removes the outputs being staged
(:func:`on_interrupt`), writes ``isasim: interrupted`` and ends the process with
``os._exit(130)``.  The Python handler runs on the main thread between two byte codes,
so it is never inside a native call; a helper thread woken by the signal (through
``signal.set_wakeup_fd``) ends the process itself when the main thread is still inside
a long compiled loop after :data:`GRACE_S` and nothing is being staged, so Ctrl-C is
prompt during a long run too.  Inside :func:`critical` (swapping an output directory
into place) the exit waits for the end of the section.
"""
from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time

EXIT_INTERRUPTED = 130
MESSAGE = b"isasim: interrupted\n"
GRACE_S = 0.3          # the helper thread's wait for the main thread's handler

_lock = threading.RLock()
_cleanups: list = []   # callables run (last first) before the exit
_critical = [0]        # depth of critical sections
_pending = [None]      # what a signal that arrived inside a critical section does at its end
_installed: list = []  # (previous handler, previous wakeup fd, pipe) while guarded
_line_open = [False]   # stderr ends inside a progress line (see :func:`stderr_line_open`)


def stderr_line_open(is_open: bool) -> None:
    """Tell the handler whether stderr's last text left a line open (the message then starts a new one)."""
    _line_open[0] = is_open


def _exit_now() -> None:
    """Run the cleanups, write the message, end the process with 130 (never returns)."""
    with _lock:
        while _cleanups:
            fn = _cleanups.pop()
            try:
                fn()
            except BaseException:    # noqa: BLE001 - nothing may stop the exit
                pass
        try:
            os.write(2, (b"\n" if _line_open[0] else b"") + MESSAGE)
        except OSError:
            pass
        os._exit(EXIT_INTERRUPTED)


def _on_sigint(signum, frame) -> None:
    if _critical[0]:
        _pending[0] = _exit_now
        return
    _exit_now()


def end_quietly_on(signum, code: int = 0) -> None:
    """End this process with ``code`` at ``signum``: at once, or at the end of the :func:`critical`
    section the signal arrives in (numba's write of a cache entry, :mod:`isasim._jit`).  For a
    helper process, which stages no outputs and has nothing to say: no clean-ups, no message."""
    def end():
        os._exit(code)

    def handler(signum, frame):
        if _critical[0]:
            _pending[0] = end
        else:
            end()
    signal.signal(signum, handler)


#: The name of :func:`install`'s helper thread (it holds no lock while it waits on its pipe: a
#: process may fork with it running, :func:`isasim.simulation.warm.start_method`).
WATCHER = "isasim-sigint"


def _watch(rfd: int) -> None:
    """Helper thread: wakes on each signal written to the wakeup fd."""
    while True:
        try:
            data = os.read(rfd, 64)
        except OSError:
            return
        if not data or data == b"\0":
            return
        if signal.SIGINT not in data:
            continue
        time.sleep(GRACE_S)          # normally the main thread's handler has ended the process by now
        with _lock:
            if _cleanups or _critical[0]:
                continue             # outputs are being staged: the main thread's handler cleans them up
            _exit_now()


def install() -> bool:
    """Install the handler (main thread only; returns False elsewhere).  Idempotent."""
    if _installed:
        return True
    if threading.current_thread() is not threading.main_thread():
        return False
    rfd, wfd = os.pipe()
    os.set_blocking(wfd, False)
    previous = signal.signal(signal.SIGINT, _on_sigint)
    old_fd = signal.set_wakeup_fd(wfd, warn_on_full_buffer=False)
    threading.Thread(target=_watch, args=(rfd,), name=WATCHER, daemon=True).start()
    _installed.append((previous, old_fd, rfd, wfd))
    return True


def uninstall() -> None:
    """Restore the previous handler and wakeup fd; stop the helper thread."""
    if not _installed:
        return
    previous, old_fd, rfd, wfd = _installed.pop()
    signal.signal(signal.SIGINT, previous)
    signal.set_wakeup_fd(old_fd)
    try:
        os.write(wfd, b"\0")
    except OSError:
        pass
    os.close(wfd)


def exit_process(code: int) -> None:
    """Flush stdout and stderr and end the process with ``code`` at once (never returns).

    The command line's last step: Python's own shutdown (tens of milliseconds with numba and
    llvmlite loaded) resets the SIGINT handler early, so a Ctrl-C during it would end the
    process without the message.  (Skips ``atexit``: a coverage tool sees nothing of it.)"""
    with _lock:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError, AttributeError):
                pass
        os._exit(code)


@contextlib.contextmanager
def guard(keep: bool = False):
    """Ctrl-C inside the block exits 130 cleanly; ``keep``: leave the handler installed afterwards."""
    fresh = not _installed and install()
    try:
        yield
    finally:
        if fresh and not keep:
            uninstall()


@contextlib.contextmanager
def on_interrupt(fn):
    """Run ``fn()`` if the process is interrupted inside the block (e.g. remove a staging directory)."""
    with _lock:
        _cleanups.append(fn)
    try:
        yield
    finally:
        with _lock:
            if fn in _cleanups:
                _cleanups.remove(fn)


@contextlib.contextmanager
def critical():
    """A SIGINT inside the block takes effect at its end (a few renames that must not be split)."""
    with _lock:
        _critical[0] += 1
    try:
        yield
    finally:
        with _lock:
            _critical[0] -= 1
            if _critical[0] == 0 and _pending[0] is not None:
                then, _pending[0] = _pending[0], None
                if then is not _exit_now or _installed:
                    then()


__all__ = ["guard", "install", "uninstall", "on_interrupt", "critical", "end_quietly_on", "exit_process",
           "EXIT_INTERRUPTED"]
