"""The hardware client of `suture run`: TM5-700 listen node and Modbus state, EndoWrist servos, supervisor, stops."""
