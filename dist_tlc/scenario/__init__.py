"""Scenarios: the paper intersection (generated from a seed) and networks a user brings."""
from .loader import Scenario, ScenarioError, load_scenario, network_layout, signal_layout

__all__ = ["Scenario", "ScenarioError", "load_scenario", "network_layout", "signal_layout"]
