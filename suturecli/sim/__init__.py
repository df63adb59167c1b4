"""PyBullet dynamic simulation: plant, computed-torque control, online RCM controller (`suture sim`).

Modules, one job each: `scene` (the plant's URDF text), `plant` (the PyBullet world), `references`
(what the controllers track on the run's time grid), `computed_torque` (eq. 12-18 and the stability
of its sampled loop), `observer` (the joint-space disturbance observer on computed torque and its
stability), `online` (the task- and joint-space outer loops, the 1 kHz hot path), `tissue`,
`tissue_track` (the needle-tissue model; its parameters are the task section in `spec.tissue_params`), `contact` (its wrench on the plant's jaw), `scene_contacts` (the robot against the table, patient and obstacles),
`runner` (the loop, logging, divergence), `config` (settings from the task and overrides, refused before
running when the loop cannot hold them), `results` (the standard summary and CSV columns); the figures
are in `suturecli.figures.sim_figures`. Heavy imports (pinocchio, pybullet, matplotlib) stay inside these modules.
"""
