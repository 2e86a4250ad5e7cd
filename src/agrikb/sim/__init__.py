"""The simulated greenhouse: the simulator (the truth the world model only believes in), scenario
files and the synthetic greenhouse generator."""
