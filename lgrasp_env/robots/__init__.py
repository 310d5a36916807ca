"""Robot models: Kinova Gen3 with a Robotiq 2F-85, loaded from MuJoCo Menagerie."""
