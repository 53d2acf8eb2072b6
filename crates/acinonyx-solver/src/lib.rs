//! acinonyx-solver
