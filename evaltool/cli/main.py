"""Entry point of the ``evaltool`` console script and ``python -m evaltool``."""

from __future__ import annotations

import argparse
import importlib
import sys

from evaltool import __version__
from evaltool.errors import EvaltoolError, FileSystemError
from evaltool.secrets import redact

#: command modules, in the order ``evaltool --help`` lists them
COMMANDS: tuple[str, ...] = (
    "evaltool.cli.score_cmd",
    "evaltool.cli.report_cmd",
    "evaltool.cli.plot_cmd",
    "evaltool.cli.inspect_cmd",
    "evaltool.cli.import_cmd",
    "evaltool.cli.datasets_cmd",
    "evaltool.cli.run_cmd",
    "evaltool.cli.ablate_cmd",
    "evaltool.cli.regress_cmd",
    "evaltool.cli.replay_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="evaltool",
        description="Offline evaluation and ablation toolkit for vision-language navigation (VLN-CE).",
    )
    parser.add_argument("--version", action="version", version=f"evaltool {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMANDS:
        importlib.import_module(module_name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 2
    try:
        return int(args.run(args) or 0)
    except EvaltoolError as exc:
        if args.debug:
            raise
        return _error_line(args.command, exc)
    except BrokenPipeError:
        return 0
    except OSError as exc:  # the one place a file-system failure becomes the user's line
        if args.debug:
            raise
        return _error_line(args.command, FileSystemError.from_os_error(exc))
    except RuntimeError as exc:  # pathlib's symlink loop (Python < 3.13); any other RuntimeError is a bug
        err = FileSystemError.from_symlink_loop(exc)
        if err is None or args.debug:
            raise
        return _error_line(args.command, err)
    except ModuleNotFoundError as exc:  # an optional package imported deeper than the command's own check
        from evaltool.extras import missing_extra

        err = missing_extra(exc, f"evaltool {args.command}")
        if err is None or args.debug:
            raise
        print(f"evaltool {args.command}: error: {err.format()}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (evaltool.runs.interrupts): what it kept is in the text
        detail = redact(str(exc)) if type(exc) is not KeyboardInterrupt else ""
        print(f"evaltool {args.command}: interrupted{' ' + detail if detail else ''}", file=sys.stderr)
        return getattr(exc, "exit_status", 130)


def _error_line(command: str, exc: EvaltoolError) -> int:
    message = " ".join(redact(exc.format()).split())  # one line, whatever a library's text holds; no secret
    print(f"evaltool {command}: error: {message}", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
