//! The committed C header must be what cbindgen generates from src/ffi.

#[test]
fn committed_header_matches_cbindgen() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("btvol-header-{}.h", std::process::id()));
    let status = std::process::Command::new("cbindgen")
        .current_dir(root)
        .args([
            "--config",
            "cbindgen.toml",
            "--crate",
            "btvol",
            "--quiet",
            "--output",
        ])
        .arg(&out)
        .status()
        .expect(
            "cbindgen not found: run scripts/install-deps.sh (installs the pinned cbindgen 0.29.4)",
        );
    assert!(status.success(), "cbindgen failed");
    let fresh = std::fs::read_to_string(&out).unwrap();
    let _ = std::fs::remove_file(&out);
    let committed = std::fs::read_to_string(root.join("include/btvol.h")).unwrap();
    assert!(
        fresh == committed,
        "include/btvol.h is stale: regenerate with `cbindgen --config cbindgen.toml --crate btvol --output include/btvol.h`"
    );
}
