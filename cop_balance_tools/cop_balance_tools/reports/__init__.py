"""What is read off a recorded run: the metrics and figures, the animation and the scene it draws,
and the generated parameter tables."""
