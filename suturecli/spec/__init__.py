"""What the user writes: the task file's schema, its physical checks and section models, and the bundled files."""
