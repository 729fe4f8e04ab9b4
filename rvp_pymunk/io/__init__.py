"""Reading and writing what robots record and what users describe: maps, point clouds,
laser logs, bags and scene files. Each format is one module; all of them produce the core's
types (:class:`~rvp_pymunk.core.environment.OccupancyGrid`, paths as ``(N, 2)`` float64)."""
