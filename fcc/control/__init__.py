"""Control building blocks every vehicle class shares: the PID law and the identification excitation (DO_SYSID)."""
