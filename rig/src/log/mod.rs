//! The run log: its records, its file (header and reader), the writer
//! that keeps the loop off the disk (one per log: `claim`), and the CSV export. Below the host
//! loop, which only hands it records. The exports: `csv` (sim-vs-real),
//! `mcap` (Foxglove), both written through `output` (atomic, never over an
//! input); `truth` reads the virtual rig's true states. `channels` and
//! `events` are what Foxglove shows of a run, for the MCAP export and the
//! live stream alike.

pub(crate) mod claim;
pub(crate) mod channels;
pub(crate) mod csv;
pub(crate) mod events;
pub(crate) mod file;
pub(crate) mod mcap;
pub(crate) mod output;
pub(crate) mod record;
pub(crate) mod samples;
pub(crate) mod truth;
pub(crate) mod writer;
