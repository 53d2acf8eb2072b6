//! acinonyx-eval
