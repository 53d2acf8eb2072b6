//! acinonyx-prior
