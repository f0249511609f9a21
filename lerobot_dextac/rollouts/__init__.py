"""Whole episodes on the simulated hand, above the simulation and the tactile controller: the scripted
teacher's demonstration, its replay through the deployment pipeline (one shared control step, also the eval
env's), and the stalled pushes the servo-stiffness estimate fits. Used by the physics check, the eval env,
the scripted-policy evaluation and the stiffness estimate."""
