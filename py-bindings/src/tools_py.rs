//! The project's Rust command-line tools inside the extension, so that one
//! wheel carries them: the wheel's `cartpend-sysid` and `cartpend-rig`
//! console scripts (`cartpend._tools`) call [`run_tool`], which runs the
//! tool's own `main` (the one its binary runs) with the GIL released.

use std::io::Write;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The tools [`run_tool`] runs.
const TOOLS: [&str; 2] = ["cartpend-sysid", "cartpend-rig"];

/// Runs the tool `name` with `argv` (the program name first, as a process
/// gets it) and returns its exit status. A tool's `--help` and its bad
/// arguments end the process, as they end the binary: call it from a
/// process of its own (the console script), not from a Python session.
#[pyfunction]
fn run_tool(py: Python<'_>, name: &str, argv: Vec<String>) -> PyResult<u8> {
    let code = match name {
        "cartpend-sysid" => py.detach(|| sysid::cli::main_with_args(argv)),
        // On the calling (the console script's main) thread, as the binary
        // runs it: it asks for SIGTERM when its parent dies, and stops the
        // loop safely on SIGINT, SIGTERM and SIGHUP.
        "cartpend-rig" => py.detach(|| rig::cli_main(argv)),
        _ => return Err(PyValueError::new_err(format!("tool: {name:?} is not one of {}", TOOLS.join(", ")))),
    };
    // A binary's stdout is flushed when its `main` returns; here the process outlives the call.
    let _ = std::io::stdout().flush();
    Ok(code)
}

/// The names `run_tool` takes.
#[pyfunction]
fn tool_names() -> Vec<&'static str> {
    TOOLS.to_vec()
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run_tool, m)?)?;
    m.add_function(wrap_pyfunction!(tool_names, m)?)?;
    Ok(())
}
