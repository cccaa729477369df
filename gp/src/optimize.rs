//! L-BFGS with a line search, seeded random restarts, progress and cancellation. (Owner: model work.)
