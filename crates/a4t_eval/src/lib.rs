//! a4t_eval (to be written).
