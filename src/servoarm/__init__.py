"""servoarm: digital twin of a six-axis industrial robot's motion chain."""
