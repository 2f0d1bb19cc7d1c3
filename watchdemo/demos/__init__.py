"""demos: segment recordings into demonstrations, retarget them into the robot's world, replay them in the env."""
