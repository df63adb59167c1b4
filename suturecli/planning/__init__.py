"""The planning pipeline of `suture plan` (docs/method.md "2. Planning a throw"): arc, wrist, RCM, compensation,
waypoints, start configuration, trajectory, and the planner that chains them; the collision checks of
every motion (`collision`), the approach to the dock pose and the air run's replanned task."""
