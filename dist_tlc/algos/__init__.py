"""RL algorithm pieces: A3C (a3c.py) and Ape-X DQN (dqn.py) losses and targets."""
