//! start-up placeholder
