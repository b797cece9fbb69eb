"""The ``pcaimit`` command: ``run`` the pipeline, ``generate`` a motion, ``compare`` on LASA.

::

    pcaimit run --case table [shelf] [--task-runner threads|processes|dask]
                [--dask-address tcp://host:8786] [--max-generations N] [--out runs]
    pcaimit generate --db runs/table/database.npz --target 0.35 -0.15 -0.25
                [--change-at 1.5 --new-target 0.40 -0.10 -0.25] [--csv m.csv] [--rrd m.rrd]
    pcaimit server start|stop|status [--idle-minutes 30]
    pcaimit compare [--quick] [--out runs/comparison]

| module | what |
|---|---|
| ``parser`` | the arguments of every subcommand, :class:`UsageError` |
| ``run_command`` | ``pcaimit run``: checked configurations, then the flow |
| ``bars`` | progress bars of a run |
| ``generate_command`` | ``pcaimit generate`` |
| ``compare_command`` | ``pcaimit compare`` |
| ``segment_command`` | ``pcaimit segment``: long captures to one file per reach |
| ``server_command`` | ``pcaimit server``: a Prefect server kept for the folder's runs |

Bad arguments and bad data print one line on stderr and exit with status 2, before
anything is written. The environment (analytics off, project-local Prefect home and
result store) is set here, before prefect or mlflow is imported.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Sequence

from ..environment import configure
from .parser import UsageError, build_parser

__all__ = ["EXIT_USAGE", "main"]

#: Exit status of bad arguments and bad input data.
EXIT_USAGE = 2


def _terminate(signum: int, frame: object) -> None:
    """SIGTERM as Ctrl-C, so that the Prefect server is stopped and the MLflow run marked
    FAILED (the cache keeps every finished task: the next run resumes there)."""
    raise KeyboardInterrupt


def _exit_now(status: int) -> None:
    """End the process without the interpreter's teardown: after a finished ``run``
    (outputs published, MLflow run ended, server stopped) it only tears down the modules
    of prefect, mlflow, rerun and pinocchio, 2-4 s measured (load 4-6) that the user
    waits for with nothing left to do. Logs and the standard streams are flushed first."""
    import logging
    import os

    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
    os._exit(status)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pcaimit`` console script; returns the exit status.

    Called without ``argv`` (as the console script), a ``run`` ends the process itself
    once it is done (:func:`_exit_now`); with ``argv`` (from Python) it returns.
    """
    status = _main(argv)
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "run":
        _exit_now(status)
    return status


def _main(argv: Sequence[str] | None) -> int:
    configure()
    signal.signal(signal.SIGTERM, _terminate)
    from pcaimit.errors import PcaimitError

    try:
        args = build_parser().parse_args(argv)
        if args.command == "run":
            from .run_command import run_command as handler
        elif args.command == "generate":
            from .generate_command import generate_command as handler
        elif args.command == "segment":
            from .segment_command import segment_command as handler
        elif args.command == "server":
            from .server_command import server_command as handler
        else:
            from .compare_command import compare_command as handler
        return handler(args)
    except UsageError as exc:
        for line in exc.args or ("",):
            msg = " ".join(str(line).split())
            print(msg if msg.startswith("pcaimit") else f"pcaimit: error: {msg}", file=sys.stderr)
        return EXIT_USAGE
    except PcaimitError as exc:
        from .run_command import flag_names

        print(f"pcaimit: error: {flag_names(' '.join(str(exc).split()))}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("pcaimit: interrupted (the next run resumes from the cache)", file=sys.stderr)
        return 130
