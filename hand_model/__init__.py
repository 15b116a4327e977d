"""The scaled kinematic hand model: anthropometry, forward and inverse kinematics. Pure numpy/scipy."""
