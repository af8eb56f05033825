//! The FMI 2.0 Co-Simulation layer (lands with issue 2).
