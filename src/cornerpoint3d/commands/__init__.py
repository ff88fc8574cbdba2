"""The ``cornerpoint3d`` command line, the top layer (docs/architecture.md).

:mod:`cornerpoint3d.commands.main` holds the table of sub-commands; each other module
is one sub-command's front end: it exposes ``add_arguments(parser)`` and
``run(args) -> int``, parses, calls a library function and prints. Nothing below
this package imports it.
"""
