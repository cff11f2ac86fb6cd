"""Launcher: starts sim_bridge and fcc together, flies scripted SITL flights."""
