//! a4t_synth (to be written).
