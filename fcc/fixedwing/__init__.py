"""The fixed-wing class (seed 001's A-37 first): trim, and -- to come -- back-stepping control and navigation.

Beside ``fcc/multirotor``; what every class shares stays in ``fcc``.
"""
