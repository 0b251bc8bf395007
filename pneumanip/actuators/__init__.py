"""Pneumatic drives: air, orifice flow, valves, lines, cylinders, chambers, friction, sensors,
and the layer that couples them to MuJoCo actuators each step (see README.md here)."""
