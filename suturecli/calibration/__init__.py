"""Set-up calibration: trocar point, instrument tip offset, wrist servo zeros (`suture calibrate`).

- `trocar`: least-squares point closest to the recorded shaft lines (trocar.py).
- `pivot`: jaw-tip offset and pivot point from poses holding the tip on one point (pivot.py).
- `wrist`: disc servo zero counts from readings with the instrument straight (wrist.py, jog.py).

Samples come from a CSV file (poses.py) or the live robot (sources.py, live.py); results go back into the
user's YAML by surgical text edits (`suturecli.files.yaml_edit`) through procedures.py. synthetic.py and study.py make
and measure synthetic data from the URDF.
"""
