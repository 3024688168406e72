//! # rig: the real-rig adapter
//!
//! Runs a policy trained in simulation on the cart-pendulum rig, at 200 Hz,
//! safely, with a complete log. Layered as TigerBeetle layers its time,
//! network and state machine; each layer imports only those below it:
//!
//! ```text
//!   deploy   session              the two ways to run: one deployment, or step by step
//!        \   /
//!       episode                   start-up -> log -> loop, written once
//!      /   |   \
//!   host  startup  address        the loop; the start-up; where the rig is (real or virtual)
//!     |     |     /      \
//!     |     |  virtual    |       the virtual rig and the simulated link
//!      \    |    /        |
//!        link  ---------- +       frames, protocol, transports, clock
//!   log, policy, convert, model, check, timing, stage, error   (below them all)
//! ```
//!
//! `live`, a deployment's live stream to Foxglove, sits between the episode
//! (which feeds it) and the host loop's record sink and the log's channels
//! (which it uses).
//!
//! Above them all, `cli`: the `cartpend-rig` command line (the binary's and
//! the Python extension's `main`), which nothing imports.
//!
//! The modules are private; what a user needs is re-exported here. The
//! wire protocol is specified in `docs/rig-protocol.md`.

mod address;
mod check;
mod cli;
mod convert;
mod deploy;
mod episode;
mod error;
mod host;
mod link;
mod live;
mod log;
mod model;
mod policy;
mod session;
mod stage;
mod startup;
mod timing;
mod r#virtual;

pub use crate::cli::main_with_args as cli_main;
pub use crate::address::{spawn_loopback, Loopback, RigAddress};
pub use crate::convert::{AmpCoding, Calibration, RawToObservation, FULL_SCALE_CODE};
pub use crate::deploy::{deploy, host_config, summary, DeployOptions, Deployment};
pub use crate::episode::{run_episode, EpisodeOutcome, EpisodePlan, EpisodeRun, Progress};
pub use crate::error::{Error, Result, StartupError};
pub use crate::host::config::{check_range, HostConfig};
pub use crate::host::control_loop::run_loop;
pub use crate::host::record::{run_meta, RecordSink};
pub use crate::host::report::{LiveStatus, RunReport};
pub use crate::host::stop::StopReason;
pub use crate::link::clock::{Clock, RealClock};
pub use crate::link::framed::Link;
pub use crate::link::guard::{choose_security, Guard, Rejected, Role, Security, Verdict, REFUSAL_EVERY};
pub use crate::link::key::{default_key_path, find_or_make_key, read_key_file, write_new_key, Key, KEY_ENV};
pub use crate::link::frames::{
    crc16, decode_frame, decode_sealed, encode_frame, encode_sealed, msg_type, payload_len, status, CommandFrame, DecodeError, Decoder,
    FaultCode, FaultReport, Frame, FrameBytes, Message, Received, Refusal, RefusalReason, Seal, SensorFrame, MAX_FRAME, PROTOCOL_VERSION,
    SYNC,
};
pub use crate::link::protocol::{safe_stop, select_fresh, REORDER_WINDOW, STOP_REPEATS};
pub use crate::link::transport::{SerialTransport, Transport, UdpTransport};
pub use crate::log::claim::LogClaim;
pub use crate::log::csv::{log_to_csv, CSV_HEADER};
pub use crate::live::address::parse_live_address;
pub use crate::live::feed::{live_feed, Item as LiveItem, LiveFeed, LiveTee, LIVE_QUEUE};
pub use crate::live::server::{LiveOptions, LiveServer, LiveStats, LIVE_END};
pub use crate::log::channels::{channels as foxglove_channels, ChannelSpec, Units as CommandUnits, TOPIC_COMMAND, TOPIC_EVENTS, TOPIC_LATCHED, TOPIC_META, TOPIC_READING, TOPIC_TRUTH};
pub use crate::log::mcap::{export_mcap, write_mcap, McapSummary, METADATA_NAME};
pub use crate::log::output::{check_log_target, check_output, write_new_file};
pub use crate::log::truth::{read_truth, truth_csv, TruthRow, TRUTH_HEADER};
pub use crate::log::file::{encode_log, log_header_bytes, parse_log, read_log, LogContents, Meta};
pub use crate::log::record::{flags, Record, RECORD_LEN};
pub use crate::log::writer::{LogWriter, FLUSH_INTERVAL, RESERVE_AHEAD};
pub use crate::model::{deployable_model, host_soft_limit_m, load_profile, rig_model};
pub use crate::policy::controllers::{policy_by_name, ControllerPolicy, LQR_RANGE_RAD};
pub use crate::policy::interface::Policy;
pub use crate::policy::mlp::MlpPolicy;
pub use crate::policy::wrappers::{Tracking, WithRange};
pub use crate::r#virtual::assistant::{ASSIST_LIFT_RAD, ASSIST_PUSH_AFTER_S};
pub use crate::r#virtual::attacker::{Attack, AttackKind, ATTACKER_ADDR, FORGED_SEQ, SECOND_HOST_ADDR};
pub use crate::r#virtual::net::{HOST_ADDR, RIG_ADDR};
pub use crate::r#virtual::config::{FaultPlan, VirtualRigConfig};
pub use crate::r#virtual::dice::Dice;
pub use crate::r#virtual::machine::RigMachine;
pub use crate::r#virtual::net::LinkFaults;
pub use crate::r#virtual::rig_episode::EpisodeRecord;
pub use crate::r#virtual::serve::{serve_virtual_rig, spawn_virtual_rig};
pub use crate::r#virtual::spec::{SimSpec, Stall};
pub use crate::r#virtual::world::{Sim, SimClock};
pub use crate::session::channel::Event;
pub use crate::session::driver::Session;
pub use crate::session::options::{SessionOptions, StartupMode};
pub use crate::stage::Stage;
pub use crate::startup::config::{Homing, StartupConfig};
pub use crate::startup::drive::run_startup;
pub use crate::startup::machine::{Action, Startup};
pub use crate::timing::{die_with_parent, make_realtime, say_stdout, timer_probe, Samples, Summary};
