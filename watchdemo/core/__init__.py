"""core: what every stage shares: errors, rotations, arm kinematics, placement in the robot's world, CLI option types."""
