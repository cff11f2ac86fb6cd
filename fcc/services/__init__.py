"""MAVLink services the FCC offers ground stations: routing, commands, telemetry."""
