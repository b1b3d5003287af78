"""Imported only by multiprocessing's fork server (`dist_tlc.procs.PRELOAD`): what every process of a
run imports before its environment, imported once here so that each fork starts with it, and the
server's name in ps/top. Never libsumo: a forked child must start its own simulation."""
from . import warmstart, wiring  # noqa: F401  (imported for the forks)
from .host import name_process
from .procs import SERVER_NAME

name_process(SERVER_NAME)
