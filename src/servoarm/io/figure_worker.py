"""A run's PNG figures, drawn in a process of their own: matplotlib's import (about 0.8 s here)
and the drawing (about 0.5 s per figure) are most of what ``servoarm run`` costs beside the
simulation. The worker starts before the run, imports matplotlib while the run is planned and
simulated on the other core, and draws while the caller writes the other files.

    with FigureWorker.started() as worker:   # before the run
        ...                                  # plan and simulate
        worker.submit(run_lines(result), out, title)
        ...                                  # the other files
        names = worker.finish()              # the figures are written

The figures are the very ones :func:`servoarm.io.figures.save_run_figures` draws in-process (the
worker calls it). The worker ignores Ctrl-C: its parent stops it, and it ends by itself when the
parent's end of the pipe closes.
"""

from __future__ import annotations

import pickle
import signal
import subprocess
import sys
import threading

from .errors import ServoarmError


class FigureWorker:
    """The process that draws one run's figures; see the module's docstring."""

    def __init__(self, process: subprocess.Popen):
        self._process = process
        self._names: list[str] | None = None

    @classmethod
    def started(cls) -> FigureWorker:
        """A worker that begins importing matplotlib at once.

        Returns
        -------
        FigureWorker
            To be used as a context manager, which stops it if it was not finished.
        """
        process = subprocess.Popen(
            [sys.executable, "-m", __name__], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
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
        from .figures import RUN_FIGURES

        try:
            pickle.dump((lines, str(out), title), self._process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
            self._process.stdin.close()
        except BrokenPipeError:
            pass  # the worker has ended: finish() says why
        self._names = [name for name, _ in RUN_FIGURES]

    def finish(self) -> list[str]:
        """Wait until the figures are written.

        Returns
        -------
        list of str
            Their file names.

        Raises
        ------
        ServoarmError
            With the worker's message, if it could not write them.
        """
        errors = self._process.stderr.read()
        self._process.wait()
        if self._process.returncode != 0 or self._names is None:
            message = errors.decode(errors="replace").strip().splitlines()
            raise ServoarmError(message[-1] if message else f"the figure worker ended with {self._process.returncode}")
        return self._names

    def stop(self) -> None:
        """End the worker (if it still runs) and reap it; what it has not written it never will."""
        if self._process.poll() is None:
            self._process.kill()
        self._process.wait()
        for pipe in (self._process.stdin, self._process.stderr):
            pipe.close()

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def main() -> int:
    """The worker's side: import matplotlib, read one run's lines from stdin, write the figures."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # The lines are read as they come, beside the import: the pipe holds only 64 KiB, and the
    # parent would wait for the rest of its write until the import were done.
    received = []
    reader = threading.Thread(target=lambda: received.append(sys.stdin.buffer.read()))
    reader.start()
    from matplotlib.figure import Figure  # noqa: F401  (the slow import, while the parent simulates)

    from .figures import save_run_figures

    reader.join()
    if not received[0]:
        return 0  # the parent stopped before its run was done
    lines, out, title = pickle.loads(received[0])
    try:
        save_run_figures(lines, out, title)
    except ServoarmError as exc:
        print(exc, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
