"""Command-line interface: argument parsing only; each command calls one library function.

Each command is a module ``evaltool/cli/<name>_cmd.py`` with ``register(subparsers)`` (argparse only,
cheap to import) and ``run(args) -> int`` (imports the library lazily). Add a command by listing its
module in :data:`evaltool.cli.main.COMMANDS`.
"""
