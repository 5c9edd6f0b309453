"""Landmark EKF-SLAM simulation (motion, sensor, world/scenario, EKF on filterpy)."""
