"""Joint angles of a session's trials: the reference method, inverse kinematics, the marker chain, their tables."""
