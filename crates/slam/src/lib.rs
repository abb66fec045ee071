//! cogmap's in-process pipeline (view + attractor + experience map), evaluation and firing-rate figures.
