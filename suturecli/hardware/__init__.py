"""The hardware client of `suture run`: TM5-700 listen node (fed and watched in every phase) and Modbus state,
EndoWrist servos, PVT streaming, supervisor, stops, and the commissioned controller facts it relies on."""
