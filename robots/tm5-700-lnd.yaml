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

# TMflow listen node and Modbus TCP state server (REFERENCE.md section 3).
tm:
  listen_port: 5890
  modbus_port: 502
  modbus_unit: 1
  pvt_dt_unit: s              # "s" (TMflow >= 1.82) or "ms" (TMflow <= 1.80)
  min_segment_s: 0.025        # the official driver drops shorter PVT segments
  approach_speed_fraction: 0.1
