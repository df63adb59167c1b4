"""PyBullet dynamic simulation: plant, computed-torque control, online RCM controller."""
