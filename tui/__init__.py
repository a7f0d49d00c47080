"""dnper-tui: watch DNPER-DDPG learn in a terminal."""
