//! a4t_geom (to be written).
