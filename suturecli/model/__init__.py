"""The robot model: robot files (YAML + URDF) loaded into Pinocchio, its kinematics and point Jacobians, plane
frames, and its collision model with a task's scene (`collision`)."""
