"""Simulated Puma fleet: model, flight control, guidance, avoidance, sensors, world."""
