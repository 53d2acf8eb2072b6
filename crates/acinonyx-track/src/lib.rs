#![no_std]
//! acinonyx-track
