"""A run's PNG figures, drawn in a process of their own: matplotlib's import (about 0.5 s here)
and the drawing (about 0.25 s per figure) would be the largest part of ``servoarm run`` beside
the simulation. The worker starts before the run, imports matplotlib while the run is planned and
simulated on the other core, and draws while the caller writes the other files.

    with FigureWorker.started() as worker:   # before the run
        ...                                  # plan and simulate
        worker.submit(run_lines(result), out, title)
        ...                                  # the other files
        names = worker.finish()              # the figures are written

The figures are the very ones :func:`servoarm.io.figures.save_run_figures` draws in-process (the
worker calls it), and it reports on its stdout whether it wrote them or why not. The worker is
never interrupted (it ignores Ctrl-C, and is not sent signals that would stop it inside
matplotlib's import with its font-cache lock held or between a temporary file and its rename):
it ends by itself, once its import is done, when the parent's end of the pipe closes without a
run, and after its figures when it was given one. Only a worker that has not ended within
STOP_TIMEOUT is killed.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import signal
import subprocess
import sys
import threading
import traceback

from .errors import ServoarmError

STOP_TIMEOUT = 10.0  # s: a worker still running this long after the parent is done is killed


class FigureWorker:
    """The process that draws one run's figures; see the module's docstring."""

    def __init__(self, process: subprocess.Popen):
        self._process = process
        self._submitted = False

    @classmethod
    def started(cls) -> FigureWorker:
        """A worker that begins importing matplotlib at once.

        Returns
        -------
        FigureWorker
            To be used as a context manager, which reaps it on the way out (stop).
        """
        # -P: not the working directory first on sys.path (a numpy.py there would be imported).
        # Its stderr is the caller's: warnings and the traceback of a crash reach the user.
        process = subprocess.Popen(
            [sys.executable, "-P", "-m", __name__], stdin=subprocess.PIPE, stdout=subprocess.PIPE
        )
        return cls(process)

    def submit(self, lines: dict, out, title: str) -> None:
        """Hand the worker a run's lines (servoarm.io.figures.run_lines), the folder and the title;
        returns at once.

        Parameters
        ----------
        lines : dict of str to (t, y)
            The thinned lines.
        out : str or pathlib.Path
            The folder the figures go to.
        title : str
            The figures' title.
        """
        with contextlib.suppress(BrokenPipeError):  # the worker has ended: finish() says why
            pickle.dump((lines, str(out), title), self._process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        self._close_input()
        self._submitted = True

    def finish(self) -> list[str]:
        """Wait until the figures are written.

        Returns
        -------
        list of str
            Their file names.

        Raises
        ------
        ServoarmError
            With the worker's message, if it could not write them (a folder it cannot write to).
        RuntimeError
            If the worker ended without a word (it crashed: its traceback is on stderr), or if no
            run was submitted.
        """
        if not self._submitted:
            raise RuntimeError("FigureWorker.finish() before submit()")
        report = self._process.stdout.read()
        self._process.wait()
        outcome, detail = pickle.loads(report) if report else ("crashed", None)
        if outcome == "written" and self._process.returncode == 0:
            return detail
        if outcome == "refused":
            raise ServoarmError(detail)
        raise RuntimeError(f"the process drawing the figures ended with exit code {self._process.returncode}")

    def dismiss(self) -> None:
        """Tell the worker that no run will come (a job without plots): it ends by itself once its
        import is done, beside the caller's work; leaving the `with` block reaps it."""
        self._close_input()

    def stop(self) -> None:
        """Let the worker end by itself and reap it: without a run at once after its import, with
        one after its figures (a Ctrl-C of the parent waits for them). Killed after STOP_TIMEOUT."""
        self._close_input()
        try:
            self._process.wait(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._process.stdout.close()

    def _close_input(self) -> None:
        with contextlib.suppress(BrokenPipeError):  # what the worker did not read is lost with it
            self._process.stdin.close()

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _report(outcome: str, detail) -> None:
    """Tell the parent how it went: "written" with the files' names, or "refused" with the
    message of a ServoarmError."""
    pickle.dump((outcome, detail), sys.stdout.buffer)
    sys.stdout.buffer.flush()


def main() -> int:
    """The worker's side: import matplotlib, read one run's lines from stdin, write the figures."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is for the parent, which waits for us
    # The lines are read as they come, beside the import: the pipe holds only 64 KiB, and the
    # parent would wait for the rest of its write until the import were done.
    received = []
    reader = threading.Thread(target=lambda: received.append(sys.stdin.buffer.read()), daemon=True)
    reader.start()
    from matplotlib.figure import Figure  # noqa: F401  (the slow import, while the parent simulates)

    from .figures import save_run_figures

    reader.join()
    if not received[0]:
        return 0  # no run came: a job without plots, or the parent stopped before its run was done
    lines, out, title = pickle.loads(received[0])
    try:
        names = save_run_figures(lines, out, title)
    except ServoarmError as exc:
        _report("refused", str(exc))
        return 2
    _report("written", names)
    return 0


if __name__ == "__main__":
    try:
        code = main()
    except BaseException:  # a crash: its traceback for the user, and no word to the parent
        traceback.print_exc()
        code = 1
    sys.stdout.flush()
    sys.stderr.flush()
    # Not the interpreter's own shutdown: after a crash in matplotlib's import the reader thread
    # still waits on stdin, whose lock would stop the shutdown with a fatal error.
    os._exit(code)
