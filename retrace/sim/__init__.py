"""The simulated Jackal's pure core: terrain slip layers, the plant, the world and its renderer.

No I/O and no clock: :class:`~retrace.sim.robot.SimulatedRobot` steps by a given dt,
:func:`~retrace.sim.renderer.render` draws a frame from a given pose. ``retrace sim`` and
``retrace camera --source sim`` are the processes around them.
"""
