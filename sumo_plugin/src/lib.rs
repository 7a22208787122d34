//! SUMO plugin (see issue 6).
