//! cogmap's rosrust nodes: thin adapters over the algorithm crates.
