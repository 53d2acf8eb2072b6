//! acinonyx-fte
