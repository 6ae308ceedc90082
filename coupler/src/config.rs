//! The `[coupling]` section of a case file.
