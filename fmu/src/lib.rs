//! FMI 2.0 co-simulation glue (see issue 5).
