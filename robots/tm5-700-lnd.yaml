# TM5-700 + instrument adapter + da Vinci EndoWrist Large Needle Driver (LND 400006).
# Everything kinematic and dynamic lives in the URDF; this file holds calibration overrides and the
# hardware settings. Provenance of every number: robots/README.md.
name: tm5-700-lnd
urdf: tm5_700_lnd.urdf

# Calibration overrides applied to the URDF at load time (null = the URDF's nominal value).
# `suture calibrate tip` writes here.
tool:
  adapter_length_m: null      # flange -> instrument reference (P); URDF nominal 0.12
  jaw_tip_offset_m: null      # [x, y, z] jaw tip in the yaw (jaw_link) frame; URDF nominal [0, 0, 0.0102]

# TMflow listen node and Modbus TCP state server (docs/hardware.md).
tm:
  listen_port: 5890
  modbus_port: 502
  modbus_unit: 1
  pvt_dt_unit: s              # "s" (TMflow >= 1.82) or "ms" (TMflow <= 1.80)
  min_segment_s: 0.025        # the official driver drops shorter PVT segments
  approach_speed_fraction: 0.1
  listen_data_timeout_s: 0.1  # set the same Data Timeout in TMflow's Listen node (README "Hardware"); 0 = off
  stop_reply_timeout_s: 0.3   # a stop must bring the arm to rest this soon, else the project is stopped (coil 7105)

# EndoWrist disc servos: four Modbus drives (TCP gateway or one RTU bus), one unit id per disc, the
# same register map on each. Assumed set-up; provenance and how to adapt it: robots/README.md "Servos".
servo:
  units: [1, 2, 3, 4]         # discs a4 (roll), a5 (pitch), a6 (blade 1), a7 (blade 2)
  port: 502                   # Modbus TCP port when --servo HOST has none
  baudrate: 115200            # Modbus RTU
  timeout_s: 0.2
  counts_per_rad: 2607.5945876176133   # 14-bit absolute encoder, 16384 counts/rev, disc direct drive
  zero_counts: [0, 0, 0, 0]   # counts at disc angle 0 (written by servo-zero calibration)
  disc_limit_rad: 3.0         # +-171.9 deg, inside the +-172 deg disc travel (docs/hardware.md "2. The EndoWrist")
  max_speed_rad_s: 6.0        # disc speed limit the drives are set to
  grip_jaw_rad: -0.35         # jaw held 20 deg squeezed past closed: a firm needle grip (dVRK range -40..80 deg)
  watchdog_s: 0.1             # no target for this long: the drive holds (written to the drives by `suture run`)
  registers:
    enable: 0                 # holding register, 1 = follow the target, 0 = stop and hold where it is
    target: 1                 # holding 1-2, int32 counts, high word first
    watchdog: 3               # holding 3, command watchdog [ms] (uint16), 0 = off
    speed: 4                  # holding 4, profile speed [counts/s] (uint16) to the target; null if the drives have none
    actual: 0                 # input 0-1, int32 counts, high word first
    status: 2                 # input 2, bit field
    fault_mask: 1             # bit 0 = fault
    watchdog_mask: 2          # bit 1 = held by the command watchdog (cleared by enabling again)

# Joint-to-disc coupling of the LND 400006 (docs/hardware.md "2. The EndoWrist", from the dVRK tool file):
# a = joint_to_disc q with q = (roll, pitch, yaw, jaw) [rad], a = (a4, a5, a6, a7) [rad].
# Joint 6 rolls the whole instrument, so the roll disc is held at zero.
coupling:
  joint_to_disc:
    - [-0.63971, 0.0,     0.0,     0.0]
    - [0.0,      0.98174, 0.0,     0.0]
    - [0.0,      0.6696,  0.82115, -0.41061]
    - [0.0,      0.6696,  0.82115, 0.41061]
  disc_to_joint:
    - [-1.5632, 0.0,     0.0,     0.0]
    - [0.0,     1.0186,  0.0,     0.0]
    - [0.0,     -0.8306, 0.6089,  0.6089]
    - [0.0,     0.0,     -1.2177, 1.2177]
  inverse_tolerance: 0.002

# How the real joints follow their commands, as `suture emulate --arm servo` models them (provenance and the
# assumptions behind every number: robots/README.md "Joint response"). Not used by plan, sim or run.
response:
  cycle_s: 0.001              # 1 kHz control cycle; a joint acts on the command one cycle late
  arm:                        # TM joints: position loop with velocity feed-forward
    bandwidth_hz: 10.0        # natural frequency, critically damped
    damping_ratio: 1.0
    accel_limit_rad_s2: [15.7, 15.7, 15.7, 19.6, 19.6, 19.6]   # full speed in 0.2 s (TMflow PTP accel time)
    stop_decel_rad_s2: [10.5, 10.5, 10.5, 13.1, 13.1, 13.1]    # controlled stop: full speed to rest in 0.3 s
  discs:                      # disc drives: profile generator + position loop
    bandwidth_hz: 20.0
    damping_ratio: 1.0
    accel_limit_rad_s2: 100.0 # servo.max_speed_rad_s (6 rad/s) in 60 ms
