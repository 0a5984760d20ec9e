"""The pusher: a planar holonomic robot with a frictionless, force-sensed push plate (the fast test robot)."""
