//! Shared helpers for the closed-loop tests.
