"""The planning pipeline of `suture plan` (DESIGN.md steps 1-6): arc, wrist, RCM, compensation,
waypoints, start configuration, trajectory, and the planner that chains them; the collision checks of
every motion (`collision`), the approach to the dock pose and the air run's replanned task."""
