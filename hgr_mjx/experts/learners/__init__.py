"""The experts' online learners (PPO, SAC), the env loop they share, and their config helper."""
