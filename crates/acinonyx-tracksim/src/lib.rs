//! acinonyx-tracksim
