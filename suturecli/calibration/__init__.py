"""Set-up calibration: trocar point, instrument tip offset, wrist servo zeros."""
