"""A loopback TM5-700 + EndoWrist servo emulator: listen node, Modbus devices, arm dynamics, faults, script parser.

The hardware client never imports this package; it imports only the client's framing and register codecs.
"""
