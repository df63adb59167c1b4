"""Commissioning (`suture commission`): measure, on the controller itself, the behaviours the TM documentation
leaves open and the dead-man stop rests on, through the controller's own protocols only (listen node, Modbus).

It uses the hardware client's modules, never the emulator: against the emulator it sees only what a real
controller would show.
"""
