"""Hardware path: TM5-700 listen node and Modbus state, EndoWrist servos, supervisor, emulator."""
