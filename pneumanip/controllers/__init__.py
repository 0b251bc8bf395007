"""Controllers: the seed's LQR (eigenvector method) and two-phase controller, a stronger servo,
point-to-point control of end-stop axes, observers, and tuning on the simulator."""
