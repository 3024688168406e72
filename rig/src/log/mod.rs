//! The run log: its records, its file (header and reader), the writer
//! that keeps the loop off the disk, and the CSV export. Below the host
//! loop, which only hands it records; room for other exports beside `csv`.

pub(crate) mod csv;
pub(crate) mod file;
pub(crate) mod record;
pub(crate) mod writer;
