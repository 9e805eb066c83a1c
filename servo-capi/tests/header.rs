//! The committed C header equals the one cbindgen generates from the sources now.
//! `SERVO_CAPI_BLESS=1 cargo test -p servo-capi --test header` rewrites it.

use std::path::Path;

#[test]
fn header_is_current() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut fresh = Vec::new();
    cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen generates the header")
        .write(&mut fresh);
    let fresh = String::from_utf8(fresh).expect("UTF-8 header");
    let path = dir.join("include/servo.h");
    if std::env::var_os("SERVO_CAPI_BLESS").is_some() {
        std::fs::write(&path, &fresh).expect("write include/servo.h");
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "servo-capi/include/servo.h is stale: regenerate it with \
         `SERVO_CAPI_BLESS=1 cargo test -p servo-capi --test header` and commit it"
    );
}
