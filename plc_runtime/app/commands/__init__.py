"""One module per ``plc-runtime`` subcommand; each has ``register(subparsers)`` and a handler.

A module adds its parser with ``set_defaults(handler=...)``; ``cli.py`` lists the modules.
"""
