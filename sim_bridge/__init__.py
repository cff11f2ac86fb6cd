"""Physics process: multirotor dynamics, environment and sensors behind the PX4 simulator MAVLink API."""
