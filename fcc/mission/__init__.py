"""Missions: items and their validation, on-disk store, and the MAVLink mission protocol."""
