//! attmc integration tests.
