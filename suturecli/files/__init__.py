"""The project's files on disk: task and robot YAML read defensively, CSV logs and JSON summaries written byte-stable."""
