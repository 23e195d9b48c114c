"""The Clearpath Jackal's motor-control MCU: rosserial protocol, kinematics, wheel models."""
