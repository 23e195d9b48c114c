"""The Jackal base driver: velocity commands to the MCU over rosserial, odometry and status back."""
