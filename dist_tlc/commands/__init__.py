"""The dist-tlc command and its subcommands (each also runs as a launch/ script).

The layout's rule (docs/design.md, "Layout"; tests/test_layout.py checks the third part):
`commands/` is argument parsing only (a subcommand's options, their checks and the call into the
code that does the work), each tool's code lives in one module or package under `tools/`, nothing in
the training path (the package outside `tools/` and `commands/`) imports `tools/`, and `launch/`
keeps only repository-maintenance scripts (builds, digests and before/after checks of a checkout,
launchers).
"""
