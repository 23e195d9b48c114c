"""``retrace camera``: frames from the simulator's renderer, a real OpenCV device, a video or a folder."""
