"""Motion execution: mink differential IK driving the Gen3's position servos."""
