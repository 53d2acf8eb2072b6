//! acinonyx-io
