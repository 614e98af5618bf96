//! Publishing a finished build: the dataset card and its tables, the hubs' metadata (Hugging
//! Face front matter, Croissant), the label-quality report, `validate`, and the typed reader
//! through which everything downstream reads a build.

pub mod card;
pub mod card_columns;
pub mod card_quality;
pub mod hub;
pub mod label_quality;
pub mod reader;
pub mod validate;
