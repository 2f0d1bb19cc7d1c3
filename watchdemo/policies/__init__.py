"""policies: the learners (GAIL, BC, PPO, scripted), their run folders and their evaluation."""
