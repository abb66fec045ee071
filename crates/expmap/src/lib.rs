//! Experience map: topological-metric graph optimised by Huber-robust non-linear least squares.
