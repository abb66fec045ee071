//! Bayesian attractor network of head-direction (ring) and grid (torus) cells, after Zeng, Li and Si.
