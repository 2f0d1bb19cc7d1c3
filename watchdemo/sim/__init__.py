"""sim: the virtual person and watch: motion, sensor model, whole sessions with their truth, UDP streaming."""
