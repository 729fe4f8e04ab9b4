"""The paper's model: the reshaping viscoelastic string and the planner around it.

Data flows down this list; no module imports one above it:

=================  ===========================================================================
``planner``        Algorithm 2: iterate passes until the path is collision-free; results
``rescue``         our departure: restart from a clearance-respecting route when the string
                   cannot change the side of an obstacle
``tighten``        our departure: a safe string settles back toward the global path under a
                   weaker force (anchors on the global path)
``reshape``        Algorithm 1: one pass: build the string, integrate to steady state, perturb
                   stuck masses, fit the spline
``string``         the pymunk bodies and springs (paper Fig. 1, eq. anchor_calc); the only
                   modules that know pymunk are this one and ``reshape``
``spline``         the smoothing spline output, evenly resampled, with curvature
``field``          the obstacle force field on a grid (paper eq. obj_force), one FFT convolution
``forcelaw``       the force law itself, a small protocol the field and the parameters share
``metrics``        cross-track error, path deviation, collision ``delta_c`` (paper section II)
``route``,         grid routes with clearance (the rescue's guide, the stale global plan)
``globalplan``
``params``         the parameters, each with its paper symbol and unit
``environment``    the sensed environment ``x_eps``: an occupancy grid of obstacle weights
``geometry``       polylines: coercion, arc length, resampling, point-segment distances
=================  ===========================================================================

See ``docs/design.md`` for the equations.
"""
