"""Ground-station command-line tools on pymavlink."""
