//! acinonyx-camera
