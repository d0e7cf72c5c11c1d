"""The simulated platform: the MuJoCo UR5e cell and the simulated operator."""
