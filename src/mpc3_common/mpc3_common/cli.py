"""How every mpc3 executable ends: exit codes, the one-line message for bad input, the traceback only for bugs.

Bad input (a config file, a parameter, an argument, a bag) is the user's to fix: one line on stderr,
`prog: error: file: key: reason` or `prog: error: parameter: reason`, and exit code 2. Anything else that escapes
is a bug in mpc3: its traceback, a line asking for a report, and exit code 70 (EX_SOFTWARE).
"""

from __future__ import annotations

import argparse
import functools
import sys
import traceback
from collections.abc import Callable
from typing import NoReturn

from .config.errors import ConfigError

EXIT_OK = 0
EXIT_FAILED = 1       # the tool ran and the thing it ran did not succeed (a failed or stalled scenario, a sweep run)
EXIT_USAGE = 2        # bad input: the message says which and why
EXIT_BUG = 70         # sysexits EX_SOFTWARE: an internal error, reported with its traceback
EXIT_INTERRUPTED = 130

REPORT_LINE = ("this is a bug in mpc3, not a problem with your input: please report it with the traceback above "
               "and the command that gave it")


class UsageError(Exception):
    """Bad input that is not a config file: str() is one `what: reason` line."""


INPUT_ERRORS: tuple[type[BaseException], ...] = (ConfigError, UsageError)


def one_line(exc: BaseException) -> str:
    """The exception as one line; a ConfigError with several problems gives its first and their count."""
    lines = [line for line in str(exc).splitlines() if line.strip()] or [type(exc).__name__]
    more = len(lines) - 1
    return lines[0] + (f" (and {more} more problem{'s' if more > 1 else ''})" if more else "")


def report_bug(prog: str, exc: BaseException) -> None:
    traceback.print_exception(exc, file=sys.stderr)
    print(f"{prog}: {REPORT_LINE}", file=sys.stderr)


def cli_main(prog: str, input_errors: tuple[type[BaseException], ...] = ()) -> Callable:
    """Decorate `main(argv) -> int`: input errors (ConfigError, UsageError and `input_errors`) print one line and
    return EXIT_USAGE, Ctrl-C returns 130, anything else is reported as a bug and returns EXIT_BUG."""
    caught = INPUT_ERRORS + tuple(input_errors)

    def decorate(main: Callable[..., int]) -> Callable[..., int]:
        @functools.wraps(main)
        def wrapper(*args, **kwargs) -> int:
            try:
                return main(*args, **kwargs)
            except caught as exc:
                print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
                return EXIT_USAGE
            except KeyboardInterrupt:
                print(f"{prog}: interrupted", file=sys.stderr)
                return EXIT_INTERRUPTED
            except SystemExit as exc:          # argparse's --help (0) and usage errors (2, line printed)
                return exc.code if isinstance(exc.code, int) else EXIT_USAGE
            except Exception as exc:  # the one place a bug is reported rather than crashed on
                report_bug(prog, exc)
                return EXIT_BUG
        return wrapper
    return decorate


class ArgumentParser(argparse.ArgumentParser):
    """argparse with the usage error as one line (no usage block) and exit code 2, like every other input error."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")
