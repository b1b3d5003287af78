"""The benchmarks of `dist-tlc bench` (dist_tlc/commands/bench.py parses their arguments):

- simulation.py: `bench env` and `bench grid`, the environments against sumo-rl and bare SUMO,
  with the scripts each episode runs in a fresh interpreter (sumo_rl_episode.py, bare_sumo.py,
  grid_episode.py);
- trainer.py: `bench a3c`, `bench apex` and `bench prefetch`, the real trainer and its parts;
- scale.py: `bench scale`, synthetic actors against the real learner;
- util.py: what they share (the benchmark config, timers, machine facts, synthetic Ape-X batches).
"""
