"""What every executable shares: one-line errors and exit codes, common options."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

from threadpoolctl import threadpool_limits

from ..errors import MemsAccelError
from ..names import namespace
from ..params import SensorParams, Value, load_parameter_file, parse_assignments

#: Exit code for bad arguments, bad parameters, missing or corrupt files.
EXIT_USAGE = 2


class ArgumentParser(argparse.ArgumentParser):
    """argparse with errors on one line: ``PROG: error: REASON``."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f'{self.prog}: error: {message}\n')


def add_parameter_options(parser: argparse.ArgumentParser) -> None:
    """``--params-file F`` and repeatable ``--set NAME=VALUE``."""
    parser.add_argument(
        '--params-file',
        metavar='F',
        help="the node's parameter YAML (config/mems_accel.yaml layout); default: built-in "
        "defaults, which are the shipped file's",
    )
    parser.add_argument(
        '--set',
        metavar='NAME=VALUE',
        action='append',
        default=[],
        dest='assignments',
        help='override one parameter (repeatable); AXIS.NAME sets one axis, e.g. '
        'z.rest_gap_m=3e-6',
    )


def add_namespace_option(parser: argparse.ArgumentParser, *, what: str) -> None:
    """``--namespace NS``: the node's namespace, for topic names (and parameter sections)."""
    parser.add_argument(
        '--namespace',
        metavar='NS',
        default='/',
        type=_namespace,
        help=f"the sensor node's namespace: {what} (default: /, the root)",
    )


def _namespace(text: str) -> str:
    try:
        return namespace(text)
    except MemsAccelError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def parameter_values(args: argparse.Namespace) -> dict[str, Value]:
    """The flat values named by ``--params-file`` and ``--set`` (checked).

    The file is read as the node in ``args.namespace`` (when the tool has that option; else
    the root namespace) reads it.
    """
    namespace = getattr(args, 'namespace', None) or '/'
    values = load_parameter_file(args.params_file, namespace=namespace) if args.params_file else {}
    values.update(parse_assignments(args.assignments))
    return values


def sensor_params(args: argparse.Namespace) -> SensorParams:
    """The sensor parameters named by ``--params-file`` and ``--set``."""
    return SensorParams.from_values(parameter_values(args))


def single_threaded_blas() -> None:
    """Keep BLAS/LAPACK on this thread for the rest of the process.

    Every matrix here is at most 6 x 6; OpenBLAS's worker threads only spin-wait after each
    call, which took the live node from 35 % to 130 % of a core with a readout filter on.
    """
    threadpool_limits(limits=1, user_api='blas')


def run(body: Callable[[Sequence[str] | None], int], argv: Sequence[str] | None, prog: str) -> int:
    """Call ``body``; a MemsAccelError becomes ``PROG: error: REASON`` and exit 2."""
    single_threaded_blas()
    try:
        return body(argv)
    except MemsAccelError as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader went away (``analyze --json | head``): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
