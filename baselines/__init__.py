"""Baselines for EANT2: NEAT (neat-python), the analytic Image Jacobian, and no movement."""
