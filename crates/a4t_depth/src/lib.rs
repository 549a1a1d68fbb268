//! a4t_depth (to be written).
