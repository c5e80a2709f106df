"""The vision policy: the chunked MLP over camera images and the robot's own state alone."""
