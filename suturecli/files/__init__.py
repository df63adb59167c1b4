"""The project's files on disk: task and robot YAML read defensively, results written byte-stable and atomically (a temporary name, then renamed), run logs written beside the control loop."""
