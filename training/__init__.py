"""Training scripts (TD3, DDPG, SAC): ``usvauv_mj.training`` installed, ``training`` here."""
