"""Training scripts (TD3, DDPG, SAC); installed as ``usvauv_mj.training``, run as scripts here."""
