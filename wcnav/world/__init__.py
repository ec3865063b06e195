"""What is: environments built from scenarios (the kinematic reference and the MuJoCo physics)."""
