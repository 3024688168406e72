//! `--profile` follows env-core's one rule for a name or a path
//! (`Profile::load`), as `cartpend` and `cartpend-sysid` do: a path ends in
//! `.toml` or holds a `/`; anything else is a built-in name.

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_cartpend-rig");

#[test]
fn a_path_without_the_toml_suffix_is_read_as_a_path() {
    let dir = std::env::temp_dir().join(format!("rig-profile-rule-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("myrig");
    let mut p = env_core::Profile::report_rig();
    p.set("rig.cart_mass_kg", 1.25).unwrap();
    std::fs::write(&path, p.to_toml_string()).unwrap();
    // The old rule (a `.toml` suffix or a built-in name) refused this path.
    let loaded = rig::load_profile(path.to_str().unwrap()).unwrap();
    assert_eq!(loaded.get("rig.cart_mass_kg").unwrap(), 1.25);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn an_unknown_name_is_refused_with_the_built_in_names_and_the_path_rule() {
    let out = Command::new(BIN)
        .args(["deploy", "--rig", "sim://", "--log", "/dev/null", "--profile", "no-such-rig", "--status-every", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("\"no-such-rig\" is not a built-in profile (report-rig"), "{err}");
    assert!(err.contains("a path ends in .toml or holds a /"), "{err}");
}
