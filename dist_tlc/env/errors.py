"""The env's error, importable without libsumo (launchers catch it before any simulation runs)."""


class SimulationError(RuntimeError):
    """SUMO refused a scenario, or failed inside an episode. At a reset it is raised (the files are
    wrong: nothing to train on); inside an episode it ends that episode (info["sim_error"]) and
    the env can be reset."""
