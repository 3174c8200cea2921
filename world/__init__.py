"""World process: pure simulation cores (kinematics, sonar, shapes, ...) and the Zenoh shell."""
