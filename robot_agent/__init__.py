"""The robot agent process: one per robot; it describes, spawns and controls its own robot."""
