//! Empty: this package only holds the criterion benches (`kernels.rs`).
