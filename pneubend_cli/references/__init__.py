"""Reference trajectories: loading, validating and generating the angle the actuator must follow."""
