//! acinonyx-model
