"""Tools around the training system, not part of it: the report (Table 1, learning speed,
figures), the soak benchmark and the benchmark helpers. Nothing in dist_tlc's training path
imports them."""
