"""Flight control computer: the Python counterpart of the seed-004 TM4C firmware."""
