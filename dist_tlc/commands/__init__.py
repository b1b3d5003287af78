"""The dist-tlc command and its subcommands (each also runs as a launch/ script).

The layout's rule, that this package is argument parsing only, is stated once, in
dist_tlc/tools/__init__.py's docstring (and docs/design.md, "Layout").
"""
