"""The live use case: the watch's arm pose drives a robot, spoken commands interrupt and guide it."""
