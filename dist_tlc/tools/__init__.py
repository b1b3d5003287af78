"""Tools around the training system, not part of it: the report (Table 1, learning speed, figures),
evaluate (its run, the network map, its CSVs and videos), the soak, the benchmarks (bench/), diagnose, same_seed and
the TensorBoard export.

The layout's rule (docs/design.md, "Layout"; tests/test_layout.py checks the third part):
`commands/` is argument parsing only (a subcommand's options, their checks and the call into the
code that does the work), each tool's code lives in one module or package under `tools/`, nothing in
the training path (the package outside `tools/` and `commands/`) imports `tools/`, and `launch/`
keeps only repository-maintenance scripts (builds, digests and before/after checks of a checkout,
launchers).
"""
