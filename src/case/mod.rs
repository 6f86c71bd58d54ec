//! Case files: the TOML model, its loading and validation, and the particle
//! set it describes.

pub mod build;
pub mod defaults;
pub mod expr;
pub mod load;
pub mod model;
pub mod shapes;

pub use load::{CaseError, load, parse};
pub use model::CaseFile;
