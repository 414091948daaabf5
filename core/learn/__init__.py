"""What learns: networks, discriminators, reward models, PPO, cloning, policy storage, evaluation."""
